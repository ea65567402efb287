//! The figure of a what-if: each signal of the role, as replayed with the changed settings and
//! as recorded, against time.

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::whatif::Series;

/// Draws `<dir>/whatif.png`; the files written.
pub fn draw(dir: &Path, title: &str, s: &Series) -> Result<Vec<PathBuf>> {
    let _ = (dir, title, s);
    anyhow::bail!("the what-if figure is not drawn yet")
}
