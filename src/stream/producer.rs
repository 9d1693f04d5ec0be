//! The producer: every input cloud read in chunks, in file order.

use crate::error::Result;
use crate::io::{open_cloud, CloudInfo};
use crate::model::PointColumns;
use std::path::PathBuf;

/// Points per read call.
pub const CHUNK: usize = 65_536;

/// What the producer saw of each cloud.
#[derive(Debug, Clone)]
pub struct CloudPass {
    /// Header facts.
    pub info: CloudInfo,
    /// Points read.
    pub points: u64,
    /// Smallest and largest finite GPS time, when the points carry time.
    pub time_range: Option<[f64; 2]>,
}

/// Reads every cloud of `paths` in chunks and hands each chunk, with the
/// file's position in `paths`, to `sink`.
pub fn read_clouds(
    paths: &[PathBuf],
    mut sink: impl FnMut(usize, &PointColumns),
) -> Result<Vec<CloudPass>> {
    let mut out = Vec::with_capacity(paths.len());
    let mut cols = PointColumns::default();
    for (k, p) in paths.iter().enumerate() {
        let mut src = open_cloud(p)?;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut n = 0u64;
        loop {
            let got = src.read_chunk(CHUNK, &mut cols)?;
            if got == 0 {
                break;
            }
            n += got as u64;
            for t in &cols.gps_time {
                if t.is_finite() {
                    lo = lo.min(*t);
                    hi = hi.max(*t);
                }
            }
            sink(k, &cols);
        }
        out.push(CloudPass {
            info: src.info().clone(),
            points: n,
            time_range: (lo <= hi).then_some([lo, hi]),
        });
    }
    Ok(out)
}
