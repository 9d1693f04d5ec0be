//! Cuts a simulated street cloud into time-ordered pieces, the way MLS
//! campaigns are delivered (one file every so many seconds of driving):
//! `cargo run --release --example split_cloud -- CLOUD.laz OUT_DIR N`.
//!
//! Writes `OUT_DIR/piece-K.laz` for K in 0..N, each with about a N-th of
//! the points, in the order they come (the simulator writes them in GPS
//! time order), with every field the simulator writes. Used by
//! `scripts/cluster_bench.sh`: a shard then reads only the pieces near its
//! stretches, as on a real campaign.
use std::path::PathBuf;
use umbral::io::las_writer::LasWriter;
use umbral::io::open_cloud;
use umbral::model::PointColumns;
use umbral::sim::{cloud_writer_config, SimConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(input), Some(out), Some(n)) = (
        args.get(1),
        args.get(2),
        args.get(3).and_then(|s| s.parse::<u64>().ok()),
    ) else {
        eprintln!("usage: split_cloud CLOUD.laz OUT_DIR N");
        std::process::exit(2);
    };
    if let Err(e) = split(input.into(), out.into(), n.max(1)) {
        eprintln!("split_cloud: {e}");
        std::process::exit(2);
    }
}

fn split(input: PathBuf, out: PathBuf, n: u64) -> umbral::error::Result<()> {
    std::fs::create_dir_all(&out).map_err(|e| umbral::error::Error::io(&out, e))?;
    let mut src = open_cloud(&input)?;
    let total = src.info().point_count.unwrap_or(0);
    let per = total.div_ceil(n).max(1);
    let cfg = cloud_writer_config(&SimConfig::default());
    let mut chunk = PointColumns::default();
    let (mut k, mut in_piece) = (0u64, 0u64);
    let mut w = LasWriter::create(&out.join("piece-0.laz"), &cfg)?;
    loop {
        let got = src.read_chunk(1 << 16, &mut chunk)?;
        if got == 0 {
            break;
        }
        let mut at = 0usize;
        while at < got {
            if in_piece == per {
                let _ = w.finish()?;
                k += 1;
                in_piece = 0;
                w = LasWriter::create(&out.join(format!("piece-{k}.laz")), &cfg)?;
            }
            let take = ((per - in_piece) as usize).min(got - at);
            let idx: Vec<usize> = (at..at + take).collect();
            w.write(&chunk.select(&idx))?;
            in_piece += take as u64;
            at += take;
        }
    }
    let _ = w.finish()?;
    println!(
        "{} pieces of up to {per} points in {}",
        k + 1,
        out.display()
    );
    Ok(())
}
