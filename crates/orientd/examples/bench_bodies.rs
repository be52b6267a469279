//! Writes the request bodies the wrk benchmarks replay (`bench/ingest.lua`):
//! `K` consecutive batches of `N` samples (1 kHz, a slowly varying rate) as
//! `json_{k}.json` and `pb_{k}.bin`, batch `k` starting at `t_ns = k·N·1 ms`.
//! Run: `cargo run --release -p orientd --example bench_bodies -- DIR N K`.

use orient_wire::json::{SampleJson, SamplesRequest};
use prost::Message;
use std::path::PathBuf;

fn main() -> std::io::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| "bench-bodies".into()));
    let n: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let k: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(50);
    std::fs::create_dir_all(&dir)?;
    for b in 0..k {
        let samples: Vec<SampleJson> = (0..n)
            .map(|i| {
                let t = (b * n + i) * 1_000_000;
                let s = t as f64 * 1e-9;
                SampleJson {
                    t_ns: t,
                    gyro: [0.3 * (0.7 * s).sin(), 0.2 * (1.3 * s).cos(), 0.5 + 0.01 * s],
                    acc: None,
                    mag: None,
                }
            })
            .collect();
        let req = SamplesRequest { samples };
        std::fs::write(
            dir.join(format!("json_{b}.json")),
            serde_json::to_vec(&req)?,
        )?;
        std::fs::write(dir.join(format!("pb_{b}.bin")), req.to_pb().encode_to_vec())?;
    }
    println!("wrote {k} batches of {n} samples to {}", dir.display());
    Ok(())
}
