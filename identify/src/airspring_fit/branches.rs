//! Loading and unloading branches of a rig test, hysteresis loops and the backbone
//! curve (the mean of loading and unloading).

use crate::error::{IdentifyError, Result, check_finite};
use crate::natfreq::turning_points;

/// Direction of a branch: loading compresses the spring (height falls).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BranchKind {
    /// Compressing: the height falls.
    Loading,
    /// Extending: the height rises.
    Unloading,
}

/// A monotone stretch of a test between two turning points of the height.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Branch {
    /// Loading or unloading.
    pub kind: BranchKind,
    /// Sample range `[start, end]`.
    pub start: usize,
    /// Last sample of the branch.
    pub end: usize,
    /// Height at its start, m.
    pub from_height_m: f64,
    /// Height at its end, m.
    pub to_height_m: f64,
}

/// Split a height history into loading and unloading branches. Turns smaller than
/// `1 %` of the height range (sensor noise) are not turns.
pub fn branches(height_m: &[f64]) -> Result<Vec<Branch>> {
    check_finite("branches", height_m)?;
    let (lo, hi) = height_m.iter().fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
    let mut turns = vec![0];
    turns.extend(turning_points(height_m, 0.01 * (hi - lo)));
    turns.push(height_m.len() - 1);
    turns.dedup();
    Ok(turns
        .windows(2)
        .filter(|w| w[1] > w[0])
        .map(|w| {
            let (a, b) = (height_m[w[0]], height_m[w[1]]);
            Branch {
                kind: if b < a { BranchKind::Loading } else { BranchKind::Unloading },
                start: w[0],
                end: w[1],
                from_height_m: a,
                to_height_m: b,
            }
        })
        .collect())
}

/// Hysteresis loop: energy dissipated per cycle, J, as ∮ F dx with x the compression,
/// averaged over the whole cycles (a loading and an unloading branch) of the test.
/// Height and load must pair sample for sample.
fn check_pair(what: &'static str, height_m: &[f64], load_n: &[f64]) -> Result<()> {
    check_finite(what, load_n)?;
    if height_m.len() != load_n.len() {
        return Err(IdentifyError::LengthMismatch { what, left: height_m.len(), right: load_n.len() });
    }
    Ok(())
}

/// Energy per whole cycle, J, or `None` without a whole cycle.
pub fn loop_area_j(height_m: &[f64], load_n: &[f64]) -> Result<Option<f64>> {
    check_pair("loop area", height_m, load_n)?;
    let b = branches(height_m)?;
    let work = |br: &Branch| -> f64 {
        (br.start..br.end).map(|i| 0.5 * (load_n[i] + load_n[i + 1]) * (height_m[i] - height_m[i + 1])).sum()
    };
    // Whole cycles run from a turn to the next turn of the same kind: leave out the
    // partial branches at the start and end of the record.
    let inner = if b.len() > 2 { &b[1..b.len() - 1] } else { &b[..0] };
    let whole: Vec<f64> = inner.chunks_exact(2).map(|w| work(&w[0]) + work(&w[1])).collect();
    Ok(if whole.is_empty() { None } else { Some(whole.iter().sum::<f64>() / whole.len() as f64) })
}

/// The backbone curve (mean of the loading and unloading branches) and the loop width,
/// on height bins of `bin_m`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Backbone {
    /// Bin centres, m.
    pub height_m: Vec<f64>,
    /// Mean load of the loading branches in each bin, N.
    pub loading_n: Vec<f64>,
    /// Mean load of the unloading branches, N.
    pub unloading_n: Vec<f64>,
    /// Their mean: the backbone, N.
    pub backbone_n: Vec<f64>,
}

/// The backbone and loop width of one test on height bins of `bin_m`.
pub fn backbone(height_m: &[f64], load_n: &[f64], bin_m: f64) -> Result<Backbone> {
    check_pair("backbone", height_m, load_n)?;
    if !(bin_m.is_finite() && bin_m > 0.0) {
        return Err(IdentifyError::BadParameter {
            what: "backbone",
            name: "bin_m",
            value: bin_m,
            why: "it must be positive",
        });
    }
    let b = branches(height_m)?;
    let (lo, hi) = height_m.iter().fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
    // Bounded before the cast: a wild height range must not overflow the bin count.
    let bins = ((hi - lo) / bin_m).floor().clamp(0.0, 99_999.0) as usize + 1;
    let mut acc = vec![[0.0f64; 4]; bins]; // sum loading, count, sum unloading, count
    for br in &b {
        for i in br.start..=br.end {
            let k = (((height_m[i] - lo) / bin_m) as usize).min(bins - 1);
            let o = if br.kind == BranchKind::Loading { 0 } else { 2 };
            acc[k][o] += load_n[i];
            acc[k][o + 1] += 1.0;
        }
    }
    let mut out = Backbone { height_m: vec![], loading_n: vec![], unloading_n: vec![], backbone_n: vec![] };
    for (k, a) in acc.iter().enumerate() {
        if a[1] > 0.0 && a[3] > 0.0 {
            let (l, u) = (a[0] / a[1], a[2] / a[3]);
            out.height_m.push(lo + (k as f64 + 0.5) * bin_m);
            out.loading_n.push(l);
            out.unloading_n.push(u);
            out.backbone_n.push(0.5 * (l + u));
        }
    }
    Ok(out)
}
