//! Forces: the fictitious-forces document on a rate ramp.

use crate::common::*;
use serde_json::{Value, json};

#[tokio::test]
async fn fictitious_forces_on_a_rate_ramp() {
    let d = Daemon::new();
    let m = 2.5;
    let r = [0.3, -0.2, 0.5];
    let v = [0.1, 0.4, -0.3];
    let q0 = qnorm([0.3, -0.1, 0.5, 0.8]);
    d.put(
        "f",
        &json!({"initial_attitude": q0, "body": {"mass": m, "point": r, "point_velocity": v}}),
    )
    .await;
    // Before any sample: ω = α = 0, so every force is zero.
    let f = d.get("/v1/streams/f/forces").await.ok(200);
    assert_eq!(f["t_ns"], Value::Null);
    for frame in ["body", "world"] {
        for k in ["centrifugal", "coriolis", "euler", "total"] {
            close(k, nums::<3>(&f[frame][k]), [0.0; 3], 0.0);
        }
    }
    // ω(t) = ω0 + a·t, 100 Hz.
    let w0 = [0.1, 0.2, -0.3];
    let acc = [0.5, -0.3, 0.2];
    let rate = |t: f64| add3(w0, scale3(t, acc));
    // One sample: α is zero until there are two.
    d.post_ok("f", &[(T0, rate(0.0))]).await;
    let f = d.get("/v1/streams/f/forces").await.ok(200);
    close(
        "α after one sample",
        nums::<3>(&f["angular_acceleration"]),
        [0.0; 3],
        0.0,
    );
    let samples: Batch = (1..=50)
        .map(|k| (T0 + k * 10 * MS, rate(k as f64 * 0.01)))
        .collect();
    d.post_ok("f", &samples).await;
    let f = d.get("/v1/streams/f/forces").await.ok(200);
    let att = d.attitude("f").await;
    let w = rate(0.5);
    assert_eq!(f["t_ns"], T0 + 500 * MS);
    assert_eq!(f["mass"], m);
    close("point", nums::<3>(&f["point"]), r, 0.0);
    close("point_velocity", nums::<3>(&f["point_velocity"]), v, 0.0);
    close("ω", nums::<3>(&f["angular_velocity"]), w, 1e-15);
    close("α", nums::<3>(&f["angular_acceleration"]), acc, 1e-9);
    let centrifugal = scale3(-m, cross(w, cross(w, r)));
    let coriolis = scale3(-2.0 * m, cross(w, v));
    let euler = scale3(-m, cross(acc, r));
    let total = add3(add3(centrifugal, coriolis), euler);
    let body = &f["body"];
    close(
        "centrifugal",
        nums::<3>(&body["centrifugal"]),
        centrifugal,
        1e-14,
    );
    close("coriolis", nums::<3>(&body["coriolis"]), coriolis, 1e-14);
    close("euler", nums::<3>(&body["euler"]), euler, 1e-8);
    close("total", nums::<3>(&body["total"]), total, 1e-8);
    let rm = matrix_of(nums::<4>(&att["quaternion"]));
    close_m("R", mat(&att["matrix"]), rm, 1e-15);
    for (k, want) in [
        ("centrifugal", centrifugal),
        ("coriolis", coriolis),
        ("euler", euler),
        ("total", total),
    ] {
        close(
            &format!("world {k}"),
            nums::<3>(&f["world"][k]),
            matvec(rm, want),
            1e-8,
        );
    }
    // A new body applies at once; the rate and attitude stay.
    d.json(
        "PATCH",
        "/v1/streams/f/body",
        &json!({"mass": 1.0, "point_velocity": [0.0, 0.0, 0.0]}),
    )
    .await
    .ok(200);
    let g = d.get("/v1/streams/f/forces").await.ok(200);
    close(
        "coriolis at rest",
        nums::<3>(&g["body"]["coriolis"]),
        [0.0; 3],
        0.0,
    );
    close(
        "centrifugal for 1 kg",
        nums::<3>(&g["body"]["centrifugal"]),
        scale3(-1.0, cross(w, cross(w, r))),
        1e-14,
    );
    assert_eq!(d.attitude("f").await, att);
}
