//! Real-time factor (simulated seconds per wall second) of the shipped scenarios,
//! physics step 0.2 ms under a 1 kHz control loop. Prints a table.
//! Run: `cargo bench -p sim --bench real_time_factor`.

use std::path::PathBuf;
use std::time::Instant;

use sim::closed_loop::ClosedLoop;
use sim::record::McapRecorder;
use sim::{NoObserver, Scenario};

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(path).unwrap()
}

fn rtf(s: &Scenario, record: bool) -> f64 {
    let mcap = std::env::temp_dir().join(format!("coop-rtf-{}.mcap", std::process::id()));
    let started = Instant::now();
    let mut cl = ClosedLoop::new(s).unwrap();
    let mut recorder = record.then(|| McapRecorder::create(&mcap, s).unwrap());
    for _ in 0..s.cycles() {
        match recorder.as_mut() {
            Some(r) => cl.cycle(r).unwrap(),
            None => cl.cycle(&mut NoObserver).unwrap(),
        }
    }
    if let Some(r) = recorder {
        r.finish().unwrap();
    }
    let wall = started.elapsed().as_secs_f64();
    std::fs::remove_file(&mcap).ok();
    s.duration / wall
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes --bench; nothing to parse.
    println!("| scenario | arms | physics step | real-time factor (no record) | with run.mcap |");
    println!("|---|---|---|---|---|");
    for name in ["two-arm-carry", "three-arm-carry"] {
        let s = scenario(name);
        assert_eq!(s.physics_step_ns, 200_000);
        let plain = median((0..5).map(|_| rtf(&s, false)).collect());
        let recorded = median((0..3).map(|_| rtf(&s, true)).collect());
        println!(
            "| {name} | {} | 0.2 ms | {plain:.1}× | {recorded:.1}× |",
            s.arms.len()
        );
    }
}
