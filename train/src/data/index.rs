//! A family's clip list, `<data>/<family>/index.tsv`.

use std::path::{Path, PathBuf};

/// One row of `index.tsv`.
#[derive(Clone, Debug)]
pub struct IndexEntry {
    /// Family (data sub-directory).
    pub family: String,
    /// Class label.
    pub class: String,
    /// Clip name.
    pub clip: String,
    /// Performer (the `subject` column; empty when the index has none).
    pub subject: String,
    /// Frames per the index.
    pub frames: usize,
    /// File path.
    pub path: PathBuf,
}

/// Read `<dir>/<family>/index.tsv` (tab-separated, a header row naming at least the columns
/// `class`, `clip` and `frames`; `subject` is optional). Clip `c` of class `k` is the file
/// `<dir>/<family>/<k>/<c>.bvh`.
pub fn read_index(dir: &Path, family: &str) -> Result<Vec<IndexEntry>, String> {
    let p = dir.join(family).join("index.tsv");
    let t = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    let mut lines = t.lines();
    let head: Vec<&str> = lines.next().unwrap_or("").split('\t').collect();
    let col = |n: &str| {
        head.iter()
            .position(|h| *h == n)
            .ok_or_else(|| format!("{}: no column {n}", p.display()))
    };
    let (ci, cc, cf) = (col("class")?, col("clip")?, col("frames")?);
    let cs = col("subject").ok();
    let mut out = Vec::new();
    for l in lines.filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = l.split('\t').collect();
        let get = |i: usize| f.get(i).copied().unwrap_or("");
        out.push(IndexEntry {
            family: family.to_string(),
            class: get(ci).to_string(),
            clip: get(cc).to_string(),
            subject: cs.map(get).unwrap_or("").to_string(),
            frames: get(cf).parse().unwrap_or(0),
            path: dir
                .join(family)
                .join(get(ci))
                .join(format!("{}.bvh", get(cc))),
        });
    }
    Ok(out)
}
