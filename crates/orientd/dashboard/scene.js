// The 3D view: the world frame (ENU, z up) with its axes and a grid, and the
// body (a box with its own x/y/z axes) turned by the stream's quaternion, seen
// through an orbit camera. three.js's Object3D.quaternion maps the object's
// coordinates to its parent's, as the contract's `q` maps body to world.

import * as THREE from './three.module.js';
import { OrbitControls } from './OrbitControls.js';

const AXIS_COLORS = [0xe5534b, 0x57ab5a, 0x539bf5]; // x red, y green, z blue

function arrow(dir, color, length) {
  return new THREE.ArrowHelper(dir, new THREE.Vector3(), length, color, 0.22 * length, 0.1 * length);
}

function axes(length, tint) {
  const g = new THREE.Group();
  const dirs = [new THREE.Vector3(1, 0, 0), new THREE.Vector3(0, 1, 0), new THREE.Vector3(0, 0, 1)];
  dirs.forEach((d, i) => {
    const c = new THREE.Color(AXIS_COLORS[i]).lerp(new THREE.Color(0x1b2430), tint);
    g.add(arrow(d, c.getHex(), length));
  });
  return g;
}

export class AttitudeScene {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(0x0f141b);
    container.appendChild(this.renderer.domElement);

    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.05, 100);
    this.camera.up.set(0, 0, 1); // the world's z is up
    this.camera.position.set(3.2, -3.6, 2.4);

    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.enableDamping = true;
    this.controls.target.set(0, 0, 0);
    this.controls.addEventListener('change', () => this.requestRender());

    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(3, -2, 5);
    this.scene.add(sun);

    const grid = new THREE.GridHelper(4, 8, 0x3a4a5c, 0x243040);
    grid.rotation.x = Math.PI / 2; // GridHelper lies in x-z; the world's ground is x-y
    this.scene.add(grid);
    this.scene.add(axes(1.8, 0.55)); // world axes, dimmed

    this.body = new THREE.Group();
    const box = new THREE.Mesh(
      new THREE.BoxGeometry(1.2, 0.7, 0.22),
      new THREE.MeshStandardMaterial({ color: 0xc9d1d9, roughness: 0.6, metalness: 0.1 }),
    );
    this.body.add(box);
    this.body.add(axes(1.1, 0));
    this.scene.add(this.body);

    this.pending = false;
    this.resize();
    new ResizeObserver(() => this.resize()).observe(container);
    this.tick = this.tick.bind(this);
    requestAnimationFrame(this.tick);
  }

  // q = [x, y, z, w], body → world.
  setAttitude(q) {
    this.body.quaternion.set(q[0], q[1], q[2], q[3]);
    this.requestRender();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth);
    const h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, true);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  requestRender() {
    this.pending = true;
  }

  tick() {
    // Damping keeps the camera moving for a moment after a drag.
    if (this.controls.update()) this.pending = true;
    if (this.pending) {
      this.pending = false;
      this.renderer.render(this.scene, this.camera);
    }
    requestAnimationFrame(this.tick);
  }
}
