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
    ///
    /// Each column is filled in its own pass over the records, which is
    /// about twice as fast as one pass pushing to every column.
    pub fn decode(&self, records: &[u8], first_index: u64, out: &mut PointColumns) {
        self.decode_geometry(records, first_index, out);
        let len = self.record_len.max(1);
        let recs = || records.chunks_exact(len);
        let byte = |o: usize| recs().map(move |r| r.get(o).copied().unwrap_or(0));
        out.intensity
            .extend(recs().map(|r| u16_at(r, 12).unwrap_or(0)));
        if self.layout.extended {
            out.return_number.extend(byte(14).map(|b| b & 0x0f));
            out.number_of_returns.extend(byte(14).map(|b| b >> 4));
            out.classification.extend(byte(16));
        } else {
            out.return_number.extend(byte(14).map(|b| b & 0x07));
            out.number_of_returns
                .extend(byte(14).map(|b| (b >> 3) & 0x07));
            out.classification.extend(byte(15).map(|b| b & 0x1f));
        }
        let psid = if self.layout.extended { 20 } else { 18 };
        out.point_source_id
            .extend(recs().map(|r| u16_at(r, psid).unwrap_or(0)));
        for (f, c) in self.extras.iter().zip(out.extra.iter_mut()) {
            c.values.extend(recs().map(|r| f.value(r)));
        }
    }

    /// The part of [`Self::decode`] that fills `x`, `y`, `z`, `gps_time`
    /// and `index` only (the other columns are left as they are): all that
    /// routing points to stretches needs.
    pub fn decode_geometry(&self, records: &[u8], first_index: u64, out: &mut PointColumns) {
        let len = self.record_len.max(1);
        let n = records.len() / len;
        let recs = || records.chunks_exact(len);
        let coord = |o: usize, scale: f64, offset: f64| {
            recs().map(move |r| f64::from(u32_at(r, o).unwrap_or(0) as i32) * scale + offset)
        };
        out.x.extend(coord(0, self.scale[0], self.offset[0]));
        out.y.extend(coord(4, self.scale[1], self.offset[1]));
        out.z.extend(coord(8, self.scale[2], self.offset[2]));
        match self.layout.gps_time {
            Some(o) => out
                .gps_time
                .extend(recs().map(|r| f64_at(r, o).unwrap_or(f64::NAN))),
            None => out.gps_time.resize(out.gps_time.len() + n, f64::NAN),
        }
        out.index.extend(first_index..first_index + n as u64);
    }
}
