//! Placeholder, replaced by the real reader.
use crate::error::{Error, Result};
use crate::io::{CloudInfo, PointSource};
use crate::model::PointColumns;
use std::path::Path;

/// Chunked reader (not written yet).
pub struct LasSource {
    info: CloudInfo,
}

impl LasSource {
    /// Opens the file.
    pub fn open(path: &Path) -> Result<Self> {
        Err(Error::bad_input(path, "reader not written yet"))
    }
}

impl PointSource for LasSource {
    fn info(&self) -> &CloudInfo {
        &self.info
    }
    fn read_chunk(&mut self, _max: usize, _out: &mut PointColumns) -> Result<usize> {
        Err(Error::Internal("reader not written yet".into()))
    }
}
