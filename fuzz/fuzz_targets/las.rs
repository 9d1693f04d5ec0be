//! LAS/LAZ: the header, VLR and EVLR parsing that opening a file runs
//! (`LasSource::open`: header checks, CRS from WKT/GeoTIFF VLRs, extra-bytes
//! descriptors, the LASzip VLR and chunk table), then the first chunks of
//! points, decoded and raw. Any panic, a non-2 exit code or an error that
//! does not name the file is a failure.
#![no_main]

use libfuzzer_sys::fuzz_target;
use umbral::io::las::LasSource;
use umbral::io::PointSource;
use umbral::model::PointColumns;

/// Points per read (a stretch reader asks for about this many).
const CHUNK: usize = 4096;
/// Reads per input at most, so that a header announcing billions of points
/// does not make one input run for minutes.
const READS: usize = 8;

fuzz_target!(
    init: umbral_fuzz::one_thread(),
    |data: &[u8]| {
        let path = umbral_fuzz::write_scratch("input.laz", data);
        let mut src = match LasSource::open(&path) {
            Ok(s) => s,
            Err(e) => return umbral_fuzz::check_error(&e, &path),
        };
        let info = src.info().clone();
        let count = info.point_count.unwrap_or(0);
        let layout = src.raw_layout();
        let mut cols = PointColumns::default();
        let mut raw = Vec::new();
        let mut read = 0u64;
        for k in 0..READS {
            // Alternate decoded and raw reads: they share the position.
            let got = if k % 2 == 0 {
                src.read_chunk(CHUNK, &mut cols).inspect(|&n| {
                    assert_eq!(cols.len(), n, "read_chunk returned {n} but filled {}", cols.len());
                })
            } else {
                src.read_raw_chunk(CHUNK, &mut raw).inspect(|&n| {
                    assert_eq!(raw.len(), n * layout.record_len, "raw chunk size");
                })
            };
            match got {
                Ok(0) => {
                    assert_eq!(read, count, "the reader stopped before the header's count");
                    break;
                }
                Ok(n) => {
                    assert!(n <= CHUNK, "asked for {CHUNK} points, got {n}");
                    read += n as u64;
                    assert!(read <= count, "read {read} points of {count}");
                }
                Err(e) => {
                    umbral_fuzz::check_error(&e, &path);
                    // A failure is sticky.
                    let again = src.read_chunk(CHUNK, &mut cols);
                    assert!(again.is_err(), "a read after a failure succeeded");
                    break;
                }
            }
        }
    }
);
