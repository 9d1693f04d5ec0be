//! Quick read-speed measure:
//! `cargo run --release --example read_speed -- FILE [CHUNK] [REPEAT] [THREADS]`.
//!
//! Reads the whole cloud in chunks of CHUNK points (default 50,000), REPEAT
//! times (default 3), on THREADS rayon threads (default: all cores; LAZ
//! chunks are decompressed in parallel, as `umbral --threads N` does), and
//! prints the points per second of the best pass. `scripts/bench.sh` parses
//! the `N points in T s` of that line.
use std::time::Instant;
use umbral::io::open_cloud;
use umbral::model::PointColumns;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: read_speed FILE [CHUNK] [REPEAT] [THREADS]");
        std::process::exit(2);
    };
    let chunk: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(50_000);
    let repeat: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    if let Some(n) = args.get(4).and_then(|s| s.parse::<usize>().ok()) {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build_global()
        {
            eprintln!("cannot start {n} threads: {e}");
            std::process::exit(2);
        }
    }
    let threads = rayon::current_num_threads();
    let mut best = f64::INFINITY;
    let mut total = 0usize;
    let mut checksum = 0.0f64;
    for _ in 0..repeat.max(1) {
        let start = Instant::now();
        let mut src = match open_cloud(std::path::Path::new(path)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(e.exit_code());
            }
        };
        let mut cols = PointColumns::default();
        total = 0;
        loop {
            match src.read_chunk(chunk, &mut cols) {
                Ok(0) => break,
                Ok(n) => {
                    total += n;
                    checksum += cols.z[n - 1];
                }
                Err(e) => {
                    eprintln!("{e}");
                    std::process::exit(e.exit_code());
                }
            }
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    println!(
        "{path}: {total} points in {:.4} s = {:.2} Mpts/s (chunk {chunk}, best of {repeat}, {threads} threads; checksum {checksum:.3})",
        best,
        total as f64 / best / 1e6
    );
}
