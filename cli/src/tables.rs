//! Tables out: typed rows from the analysis become CSV and Parquet files through polars.
//!
//! polars lives only in this crate (it is most of a clean build), so the science crates'
//! tests neither compile nor link it. Units are in the column names.

use crate::atomic;
use polars::prelude::*;
use std::path::Path;

/// A column of a table under construction.
pub enum Values {
    F64(Vec<Option<f64>>),
    U64(Vec<Option<u64>>),
    Str(Vec<String>),
}

/// A table built column by column; every column must have the same length.
#[derive(Default)]
pub struct Table {
    columns: Vec<(String, Values)>,
}

impl Table {
    pub fn f64(&mut self, name: &str, v: Vec<Option<f64>>) -> &mut Self {
        // NaN never reaches a table: an undefined value is empty (null).
        let v = v.into_iter().map(|x| x.filter(|x| x.is_finite())).collect();
        self.columns.push((name.to_string(), Values::F64(v)));
        self
    }
    pub fn u64(&mut self, name: &str, v: Vec<Option<u64>>) -> &mut Self {
        self.columns.push((name.to_string(), Values::U64(v)));
        self
    }
    pub fn str(&mut self, name: &str, v: Vec<String>) -> &mut Self {
        self.columns.push((name.to_string(), Values::Str(v)));
        self
    }

    fn frame(&self) -> PolarsResult<DataFrame> {
        let cols: Vec<Column> = self
            .columns
            .iter()
            .map(|(name, v)| match v {
                Values::F64(x) => Column::new(name.as_str().into(), x.as_slice()),
                Values::U64(x) => Column::new(name.as_str().into(), x.as_slice()),
                Values::Str(x) => Column::new(name.as_str().into(), x.as_slice()),
            })
            .collect();
        DataFrame::new_infer_height(cols)
    }

    /// Writes `<stem>.csv` and `<stem>.parquet` atomically.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<(), String> {
        self.write_only(dir, stem, "csv")?;
        self.write_only(dir, stem, "parquet")
    }

    /// Writes `<stem>.<ext>` atomically, `ext` being `csv` or `parquet`.
    pub fn write_only(&self, dir: &Path, stem: &str, ext: &str) -> Result<(), String> {
        let mut df = self.frame().map_err(|e| format!("table {stem}: {e}"))?;
        let mut bytes = Vec::new();
        match ext {
            "csv" => CsvWriter::new(&mut bytes).finish(&mut df).map(|_| ()),
            "parquet" => ParquetWriter::new(&mut bytes).finish(&mut df).map(|_| ()),
            other => return Err(format!("table {stem}: unknown table format .{other}")),
        }
        .map_err(|e| format!("table {stem}: {e}"))?;
        let path = dir.join(format!("{stem}.{ext}"));
        atomic::write_file(&path, &bytes)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}
