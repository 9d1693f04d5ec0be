//! Decoding of uncompressed LAS point records (as stored in a LAS file or as
//! produced by the LAZ decompressor) into [`PointColumns`].

use crate::io::las_extra::ExtraField;
use crate::io::las_header::{f64_at, u16_at, u32_at, FormatLayout};
use crate::model::{ExtraColumn, PointColumns};

/// Everything needed to decode the records of one file.
#[derive(Debug, Clone)]
pub(crate) struct RecordDecoder {
    pub layout: FormatLayout,
    pub record_len: usize,
    pub scale: [f64; 3],
    pub offset: [f64; 3],
    pub extras: Vec<ExtraField>,
}

impl RecordDecoder {
    /// Makes `out.extra` hold exactly this file's extra columns, in order.
    pub fn prepare(&self, out: &mut PointColumns) {
        let same = out.extra.len() == self.extras.len()
            && out
                .extra
                .iter()
                .zip(&self.extras)
                .all(|(c, f)| c.name == f.name);
        if !same {
            out.extra = self
                .extras
                .iter()
                .map(|f| ExtraColumn {
                    name: f.name.clone(),
                    values: Vec::new(),
                })
                .collect();
        }
    }

    /// Appends the whole records in `records` to `out`, numbering them from
    /// `first_index`. `out.extra` must have been set up by [`Self::prepare`].
    pub fn decode(&self, records: &[u8], first_index: u64, out: &mut PointColumns) {
        let len = self.record_len.max(1);
        let n = records.len() / len;
        out.reserve(n);
        for c in &mut out.extra {
            c.values.reserve(n);
        }
        let [sx, sy, sz] = self.scale;
        let [ox, oy, oz] = self.offset;
        let gps = self.layout.gps_time;
        let extended = self.layout.extended;
        let psid_at = if extended { 20 } else { 18 };
        let i32_at = |r: &[u8], o: usize| u32_at(r, o).unwrap_or(0) as i32;
        for (k, rec) in records.chunks_exact(len).enumerate() {
            out.x.push(f64::from(i32_at(rec, 0)) * sx + ox);
            out.y.push(f64::from(i32_at(rec, 4)) * sy + oy);
            out.z.push(f64::from(i32_at(rec, 8)) * sz + oz);
            out.intensity.push(u16_at(rec, 12).unwrap_or(0));
            let returns = rec.get(14).copied().unwrap_or(0);
            if extended {
                out.return_number.push(returns & 0x0f);
                out.number_of_returns.push(returns >> 4);
                out.classification.push(rec.get(16).copied().unwrap_or(0));
            } else {
                out.return_number.push(returns & 0x07);
                out.number_of_returns.push((returns >> 3) & 0x07);
                out.classification
                    .push(rec.get(15).copied().unwrap_or(0) & 0x1f);
            }
            out.point_source_id.push(u16_at(rec, psid_at).unwrap_or(0));
            out.gps_time.push(match gps {
                Some(o) => f64_at(rec, o).unwrap_or(f64::NAN),
                None => f64::NAN,
            });
            out.index.push(first_index + k as u64);
            for (f, c) in self.extras.iter().zip(out.extra.iter_mut()) {
                c.values.push(f.value(rec));
            }
        }
    }
}
