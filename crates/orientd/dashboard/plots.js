// Scrolling plots of the last 30 s of one stream (uPlot), on the stream's own
// clock (`t_ns`, seconds since its first shown sample).

import uPlot from './uPlot.esm.js';

export const WINDOW_S = 30;
const COLORS = ['#e5534b', '#57ab5a', '#539bf5', '#c69026'];

// One chart: a time column and `labels.length` value columns.
class Chart {
  constructor(parent, title, unit, labels) {
    this.el = document.createElement('div');
    this.el.className = 'plot';
    parent.appendChild(this.el);
    this.cols = [[], ...labels.map(() => [])];
    this.plot = new uPlot({
      title: `${title} (${unit})`,
      width: 400,
      height: 170,
      scales: { x: { time: false } },
      legend: { live: false },
      cursor: { drag: { x: false, y: false } },
      axes: [
        { stroke: '#8b949e', grid: { stroke: '#243040' }, label: 't (s)', size: 36 },
        { stroke: '#8b949e', grid: { stroke: '#243040' }, size: 56 },
      ],
      series: [
        {},
        ...labels.map((l, i) => ({ label: l, stroke: COLORS[i % COLORS.length], width: 1.5 })),
      ],
    }, this.cols, this.el);
  }

  push(t, values) {
    this.cols[0].push(t);
    values.forEach((v, i) => this.cols[i + 1].push(v));
    const cut = t - WINDOW_S;
    let n = 0;
    while (n < this.cols[0].length && this.cols[0][n] < cut) n++;
    if (n > 0) this.cols.forEach((c) => c.splice(0, n));
  }

  clear() {
    this.cols.forEach((c) => { c.length = 0; });
  }

  draw(width) {
    if (width && Math.abs(width - this.plot.width) > 2) {
      this.plot.setSize({ width, height: 170 });
    }
    this.plot.setData(this.cols);
  }

  setVisible(v) {
    this.el.hidden = !v;
  }
}

export class StreamPlots {
  constructor(parent) {
    this.parent = parent;
    this.euler = new Chart(parent, 'Euler angles', 'deg', ['roll', 'pitch', 'yaw']);
    this.rate = new Chart(parent, 'body rate', 'rad/s', ['x', 'y', 'z']);
    this.bias = new Chart(parent, 'gyro bias', 'rad/s', ['x', 'y', 'z', 'σ']);
    this.force = new Chart(parent, 'fictitious force, body, total', 'N', ['x', 'y', 'z']);
    this.charts = [this.euler, this.rate, this.bias, this.force];
    this.origin_ns = null;
    this.dirty = false;
    this.bias.setVisible(false);
    setInterval(() => this.redraw(), 200);
  }

  // Seconds on the stream's clock; a stream that went back in time (replaced)
  // starts the plots again.
  time(t_ns) {
    if (this.origin_ns === null || t_ns < this.origin_ns) {
      this.reset();
      this.origin_ns = t_ns;
    }
    return (t_ns - this.origin_ns) * 1e-9;
  }

  reset() {
    this.charts.forEach((c) => c.clear());
    this.origin_ns = null;
    this.dirty = true;
  }

  addAttitude(doc) {
    if (doc.t_ns === null || doc.t_ns === undefined) return;
    const t = this.time(doc.t_ns);
    if (this.euler.cols[0].length && t <= this.euler.cols[0].at(-1)) return;
    const deg = 180 / Math.PI;
    this.euler.push(t, [doc.euler.roll * deg, doc.euler.pitch * deg, doc.euler.yaw * deg]);
    this.rate.push(t, doc.angular_velocity);
    const hasBias = Array.isArray(doc.gyro_bias);
    this.bias.setVisible(hasBias);
    if (hasBias) {
      const s = typeof doc.gyro_bias_sigma === 'number' ? doc.gyro_bias_sigma : null;
      this.bias.push(t, [...doc.gyro_bias, s]);
    }
    this.dirty = true;
  }

  addForces(doc) {
    if (doc.t_ns === null || doc.t_ns === undefined || this.origin_ns === null) return;
    const t = this.time(doc.t_ns);
    if (this.force.cols[0].length && t <= this.force.cols[0].at(-1)) return;
    this.force.push(t, doc.body.total);
    this.dirty = true;
  }

  redraw() {
    if (!this.dirty || this.parent.offsetParent === null) return;
    this.dirty = false;
    this.charts.forEach((c) => { if (!c.el.hidden) c.draw(Math.max(200, c.el.clientWidth)); });
  }
}
