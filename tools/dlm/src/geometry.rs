//! Panel geometry: the panel file (`panels.json`), a programmatic wing layout for tests, the
//! derived quantities of each panel and every geometric check.
//!
//! # Panel definition
//!
//! A panel is a flat quadrilateral (a trapezoid with streamwise side edges in the usual lattice)
//! with corners P1 front-left, P2 rear-left, P3 rear-right, P4 front-right, in the aero frame
//! (x downstream, y right, z up). With `l1 = P2 − P1`, `l2 = P3 − P4` (the chordwise edges),
//! `b1 = P4 − P1` (front edge), `b2 = P3 − P2` (rear edge), `lm = (l1 + l2)/2`, `bm = (b1 + b2)/2`:
//!
//! - normal `n = (l1 × b1)/|l1 × b1|` (up on a wing);
//! - area `A = |lm × bm|`; streamwise chord `Δx = lm · e_x` (the `Δx` of Albano & Rodden);
//! - normalwash (control) point `P1 + 0.75 lm + 0.5 b1` (3/4 chord, mid-span);
//! - doublet (load) line from `P1 + 0.25 l1` to `P4 + 0.25 l2` (1/4 chord), its midpoint the
//!   load point `P1 + 0.25 lm + 0.5 b1`;
//! - the doublet line's half-length projected on the y–z plane `e`, its dihedral `γ`
//!   (`cos γ = Δy/2e`, `sin γ = Δz/2e`) and sweep `tan Λ = Δx/2e`: the local frame of the
//!   kernel (Albano & Rodden 1969).
//!
//! # Checks ([`PanelSet::new`])
//!
//! Each defect is an error naming the 0-based panel index: a non-finite corner; zero area,
//! zero chord or zero span (degenerate); chordwise edges pointing upstream, front and rear edges
//! or the two chordwise edges pointing opposite ways (corners out of order, a twisted panel);
//! a normal pointing down (`n_z < 0`: the corners are mirrored, negative span); and a normalwash
//! point lying on another panel's doublet line (the kernel is singular there).

use serde::Deserialize;

use crate::DlmError;

/// A point or vector in the aero frame, m.
pub type Vec3 = [f64; 3];

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// One panel: its four corners P1 front-left, P2 rear-left, P3 rear-right, P4 front-right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Panel {
    pub corners: [Vec3; 4],
}

/// The derived quantities of a panel (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelGeom {
    pub normal: Vec3,
    pub area: f64,
    /// Streamwise chord Δx (m).
    pub chord: f64,
    /// Normalwash (control) point, 3/4 chord at mid-span.
    pub control: Vec3,
    /// Load point: the midpoint of the doublet line.
    pub load: Vec3,
    /// Doublet line ends (left, right), 1/4 chord.
    pub line: [Vec3; 2],
    /// Half-length `e` of the doublet line projected on the y–z plane.
    pub semispan: f64,
    pub cos_dihedral: f64,
    pub sin_dihedral: f64,
    pub tan_sweep: f64,
}

impl PanelGeom {
    fn from_panel(p: &Panel) -> PanelGeom {
        let [p1, p2, p3, p4] = p.corners;
        let l1 = sub(p2, p1);
        let l2 = sub(p3, p4);
        let b1 = sub(p4, p1);
        let b2 = sub(p3, p2);
        let lm = scale(add(l1, l2), 0.5);
        let bm = scale(add(b1, b2), 0.5);
        let nv = cross(l1, b1);
        let nn = norm(nv);
        let normal = if nn > 0.0 { scale(nv, 1.0 / nn) } else { [0.0; 3] };
        let area = norm(cross(lm, bm));
        let control = add(add(p1, scale(lm, 0.75)), scale(b1, 0.5));
        let load = add(add(p1, scale(lm, 0.25)), scale(b1, 0.5));
        let a = add(p1, scale(l1, 0.25));
        let b = add(p4, scale(l2, 0.25));
        let d = sub(b, a);
        let two_e = (d[1] * d[1] + d[2] * d[2]).sqrt();
        let (c, s, t) = if two_e > 0.0 { (d[1] / two_e, d[2] / two_e, d[0] / two_e) } else { (1.0, 0.0, 0.0) };
        PanelGeom {
            normal,
            area,
            chord: lm[0],
            control,
            load,
            line: [a, b],
            semispan: 0.5 * two_e,
            cos_dihedral: c,
            sin_dihedral: s,
            tan_sweep: t,
        }
    }
}

/// A validated set of panels with their derived quantities.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelSet {
    pub panels: Vec<Panel>,
    pub geom: Vec<PanelGeom>,
    /// Surface name of each panel (may be empty strings).
    pub surface: Vec<String>,
}

impl PanelSet {
    /// Validate the panels (see the module documentation) and derive their geometry.
    pub fn new(panels: Vec<Panel>, surface: Vec<String>) -> Result<PanelSet, DlmError> {
        if panels.is_empty() {
            return Err(DlmError::Input { what: "panels".into(), message: "no panels".into() });
        }
        if !surface.is_empty() && surface.len() != panels.len() {
            return Err(DlmError::Input {
                what: "surface".into(),
                message: format!("{} names for {} panels", surface.len(), panels.len()),
            });
        }
        let surface = if surface.is_empty() { vec![String::new(); panels.len()] } else { surface };
        let mut geom = Vec::with_capacity(panels.len());
        for (index, p) in panels.iter().enumerate() {
            check_panel(index, p)?;
            geom.push(PanelGeom::from_panel(p));
        }
        check_control_points(&geom)?;
        Ok(PanelSet { panels, geom, surface })
    }

    pub fn len(&self) -> usize {
        self.panels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.panels.is_empty()
    }

    /// Total planform area (sum of the panel areas).
    pub fn area(&self) -> f64 {
        self.geom.iter().map(|g| g.area).sum()
    }
}

fn check_panel(index: usize, p: &Panel) -> Result<(), DlmError> {
    let err = |message: String| DlmError::Panel { index, message };
    for (c, pt) in p.corners.iter().enumerate() {
        if pt.iter().any(|v| !v.is_finite()) {
            return Err(err(format!("corner P{} = {:?} is not finite", c + 1, pt)));
        }
    }
    let [p1, p2, p3, p4] = p.corners;
    let l1 = sub(p2, p1);
    let l2 = sub(p3, p4);
    let b1 = sub(p4, p1);
    let b2 = sub(p3, p2);
    let size = [l1, l2, b1, b2].iter().map(|v| norm(*v)).fold(0.0, f64::max);
    if size == 0.0 {
        return Err(err("degenerate: all four corners coincide".into()));
    }
    let tol = 1e-9 * size;
    let crossed = |u: Vec3, v: Vec3| norm(u) > tol && norm(v) > tol && dot(u, v) <= 0.0;
    if crossed(l1, l2) || crossed(b1, b2) {
        return Err(err("corners out of order: the panel is twisted (crossed edges); expected P1 front-left, \
             P2 rear-left, P3 rear-right, P4 front-right"
            .into()));
    }
    let lm = scale(add(l1, l2), 0.5);
    let bm = scale(add(b1, b2), 0.5);
    if norm(lm) <= tol {
        return Err(err("degenerate: zero chord (P2 = P1 and P3 = P4)".into()));
    }
    let span_yz = |v: Vec3| (v[1] * v[1] + v[2] * v[2]).sqrt();
    if span_yz(b1) <= tol && span_yz(b2) <= tol {
        return Err(err("degenerate: zero span (front and rear edges have no y-z extent)".into()));
    }
    if lm[0] <= tol {
        return Err(err(format!(
            "inverted: the chordwise edges point upstream (mean P1->P2 / P4->P3 has x = {:.6e}); \
             corners must be P1 front-left, P2 rear-left, P3 rear-right, P4 front-right",
            lm[0]
        )));
    }
    let area = norm(cross(lm, bm));
    if area <= tol * size {
        return Err(err("degenerate: zero area".into()));
    }
    let nv = cross(l1, b1);
    let nn = norm(nv);
    if nn <= tol * size {
        return Err(err("degenerate: the front edge is parallel to the chordwise edge".into()));
    }
    let nz = nv[2] / nn;
    if nz < -1e-9 {
        return Err(err(format!(
            "inverted: the normal points down (n_z = {nz:.4}): negative span, the corners are mirrored; \
             expected P1 front-left, P2 rear-left, P3 rear-right, P4 front-right"
        )));
    }
    Ok(())
}

/// Distance from point `p` to the segment `a`–`b`.
fn segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f64 {
    let d = sub(b, a);
    let dd = dot(d, d);
    let t = if dd > 0.0 { (dot(sub(p, a), d) / dd).clamp(0.0, 1.0) } else { 0.0 };
    norm(sub(p, add(a, scale(d, t))))
}

fn check_control_points(geom: &[PanelGeom]) -> Result<(), DlmError> {
    let size = geom.iter().map(|g| g.chord.max(2.0 * g.semispan)).fold(0.0, f64::max);
    for (r, gr) in geom.iter().enumerate() {
        for (s, gs) in geom.iter().enumerate() {
            if r == s {
                continue;
            }
            // quick reject by distance to the load point
            let far = norm(sub(gr.control, gs.load)) > size + 2.0 * gs.semispan.max(gs.chord);
            if far {
                continue;
            }
            let tol = 1e-6 * gs.chord.min(2.0 * gs.semispan).max(1e-12);
            if segment_distance(gr.control, gs.line[0], gs.line[1]) <= tol {
                return Err(DlmError::Panel {
                    index: r,
                    message: format!(
                        "normalwash point {:?} lies on the doublet line of panel {s} (the kernel is singular there)",
                        gr.control
                    ),
                });
            }
        }
    }
    Ok(())
}

/// The panel file, `panels.json`: `panels` (corner lists), optional `surface`, `mach`,
/// `b_ref_semichord`, `k`; description strings (`frame`, `corners`, `points`) are ignored.
#[derive(Debug, Clone, Deserialize)]
pub struct PanelFile {
    pub panels: Vec<[Vec3; 4]>,
    #[serde(default)]
    pub surface: Vec<String>,
    pub mach: Option<f64>,
    pub b_ref_semichord: Option<f64>,
    pub k: Option<Vec<f64>>,
    #[serde(default)]
    pub frame: Option<String>,
    #[serde(default)]
    pub corners: Option<String>,
    #[serde(default)]
    pub points: Option<String>,
}

impl PanelFile {
    /// Read and parse a panel file (not yet validated: see [`PanelFile::panel_set`]).
    pub fn read(path: &std::path::Path) -> Result<PanelFile, DlmError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| DlmError::File { file: file.clone(), message: format!("cannot read: {e}") })?;
        Self::parse(&text, &file)
    }

    /// Parse the JSON text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<PanelFile, DlmError> {
        let pf: PanelFile = serde_json::from_str(text)
            .map_err(|e| DlmError::File { file: file.to_string(), message: format!("invalid panel file: {e}") })?;
        if let Some(b) = pf.b_ref_semichord {
            if !(b.is_finite() && b > 0.0) {
                return Err(DlmError::File {
                    file: file.to_string(),
                    message: format!("b_ref_semichord = {b}: must be finite and > 0"),
                });
            }
        }
        Ok(pf)
    }

    /// Validate the panels; errors are prefixed with the file name.
    pub fn panel_set(&self, file: &str) -> Result<PanelSet, DlmError> {
        let panels = self.panels.iter().map(|c| Panel { corners: *c }).collect();
        PanelSet::new(panels, self.surface.clone())
            .map_err(|e| DlmError::File { file: file.to_string(), message: e.to_string() })
    }
}

/// Spanwise division of a wing laid out by [`WingSpec`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spacing {
    Uniform,
    /// Cosine spacing (strips narrow toward the tips), for the 2-D limit tests.
    Cosine,
}

/// A straight tapered, swept, dihedral wing of `nx × ny` panels per side (for tests and
/// examples). The root leading edge is at `root_le`; the right half runs to `y = semispan`
/// (measured in the y–z plane along the dihedral); with `both_sides` the left half is its
/// mirror image and the wing is one lattice of `2 ny` strips.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingSpec {
    pub root_le: Vec3,
    pub root_chord: f64,
    pub tip_chord: f64,
    pub semispan: f64,
    /// Leading-edge sweep, degrees (positive: tips aft).
    pub sweep_le_deg: f64,
    /// Dihedral, degrees (positive: tips up).
    pub dihedral_deg: f64,
    pub nx: usize,
    pub ny: usize,
    pub both_sides: bool,
    pub spacing: Spacing,
}

impl WingSpec {
    /// A rectangular wing of span `span`, chord `chord`, centred on the origin.
    pub fn rectangular(span: f64, chord: f64, nx: usize, ny_per_side: usize) -> WingSpec {
        WingSpec {
            root_le: [0.0; 3],
            root_chord: chord,
            tip_chord: chord,
            semispan: 0.5 * span,
            sweep_le_deg: 0.0,
            dihedral_deg: 0.0,
            nx,
            ny: ny_per_side,
            both_sides: true,
            spacing: Spacing::Uniform,
        }
    }

    /// The panels, strip by strip from the left tip (or the root for a half wing) to the right
    /// tip, chordwise from the leading edge within each strip.
    pub fn panels(&self) -> Vec<Panel> {
        let (ny, nx) = (self.ny.max(1), self.nx.max(1));
        let tan_le = self.sweep_le_deg.to_radians().tan();
        let (cg, sg) = (self.dihedral_deg.to_radians().cos(), self.dihedral_deg.to_radians().sin());
        let eta = |j: usize| -> f64 {
            let t = j as f64 / ny as f64;
            match self.spacing {
                Spacing::Uniform => t,
                Spacing::Cosine => (0.5 * std::f64::consts::PI * t).sin(),
            }
        };
        // station at spanwise fraction t of the right half: (x_le, y, z, chord)
        let station = |t: f64, side: f64| -> (Vec3, f64) {
            let s = t * self.semispan;
            let le = [self.root_le[0] + s * tan_le, self.root_le[1] + side * s * cg, self.root_le[2] + s * sg];
            (le, self.root_chord + t * (self.tip_chord - self.root_chord))
        };
        let mut strips: Vec<(f64, f64, f64)> = Vec::new(); // (t_left, t_right, side)
        if self.both_sides {
            for j in (0..ny).rev() {
                strips.push((eta(j + 1), eta(j), -1.0));
            }
        }
        for j in 0..ny {
            strips.push((eta(j), eta(j + 1), 1.0));
        }
        let mut out = Vec::with_capacity(strips.len() * nx);
        for (tl, tr, side) in strips {
            let (le_l, c_l) = station(tl, side);
            let (le_r, c_r) = station(tr, side);
            for i in 0..nx {
                let f0 = i as f64 / nx as f64;
                let f1 = (i + 1) as f64 / nx as f64;
                let at = |le: Vec3, c: f64, f: f64| [le[0] + f * c, le[1], le[2]];
                out.push(Panel {
                    corners: [at(le_l, c_l, f0), at(le_l, c_l, f1), at(le_r, c_r, f1), at(le_r, c_r, f0)],
                });
            }
        }
        out
    }

    /// The validated panel set.
    pub fn panel_set(&self) -> Result<PanelSet, DlmError> {
        PanelSet::new(self.panels(), Vec::new())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_panel() -> Panel {
        Panel { corners: [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0], [0.0, 2.0, 0.0]] }
    }

    #[test]
    fn derived_quantities() {
        let g = PanelGeom::from_panel(&unit_panel());
        assert_eq!(g.normal, [0.0, 0.0, 1.0]);
        assert!((g.area - 2.0).abs() < 1e-15);
        assert!((g.chord - 1.0).abs() < 1e-15);
        assert_eq!(g.control, [0.75, 1.0, 0.0]);
        assert_eq!(g.load, [0.25, 1.0, 0.0]);
        assert!((g.semispan - 1.0).abs() < 1e-15);
        assert_eq!(g.tan_sweep, 0.0);
    }

    #[test]
    fn defects_are_named() {
        let mut p = unit_panel();
        p.corners[1] = p.corners[0];
        p.corners[2] = p.corners[3];
        let e = PanelSet::new(vec![unit_panel(), p], vec![]).unwrap_err().to_string();
        assert!(e.starts_with("panel 1: degenerate: zero chord"), "{e}");

        let mut p = unit_panel();
        p.corners.swap(0, 3);
        p.corners.swap(1, 2);
        let e = PanelSet::new(vec![p], vec![]).unwrap_err().to_string();
        assert!(e.starts_with("panel 0: inverted: the normal points down"), "{e}");

        let mut p = unit_panel();
        p.corners.swap(0, 1);
        p.corners.swap(2, 3);
        let e = PanelSet::new(vec![p], vec![]).unwrap_err().to_string();
        assert!(e.starts_with("panel 0: inverted: the chordwise edges point upstream"), "{e}");

        let mut p = unit_panel();
        p.corners.swap(2, 3);
        let e = PanelSet::new(vec![p], vec![]).unwrap_err().to_string();
        assert!(e.contains("panel 0: corners out of order"), "{e}");

        let mut p = unit_panel();
        p.corners[3][1] = 0.0;
        p.corners[2][1] = 0.0;
        let e = PanelSet::new(vec![p], vec![]).unwrap_err().to_string();
        assert!(e.starts_with("panel 0: degenerate: zero span"), "{e}");

        let mut p = unit_panel();
        p.corners[0][2] = f64::NAN;
        let e = PanelSet::new(vec![p], vec![]).unwrap_err().to_string();
        assert!(e.starts_with("panel 0: corner P1"), "{e}");
    }

    #[test]
    fn control_point_on_a_doublet_line() {
        // A second panel whose doublet line passes through the first panel's normalwash point.
        let a = unit_panel();
        let b = Panel { corners: [[0.5, 0.5, 0.0], [1.5, 0.5, 0.0], [1.5, 1.5, 0.0], [0.5, 1.5, 0.0]] };
        let e = PanelSet::new(vec![a, b], vec![]).unwrap_err().to_string();
        assert!(e.starts_with("panel 0: normalwash point"), "{e}");
        assert!(e.contains("doublet line of panel 1"), "{e}");
    }

    #[test]
    fn wing_layout() {
        let w = WingSpec {
            root_le: [1.0, 0.0, 0.5],
            root_chord: 2.0,
            tip_chord: 1.0,
            semispan: 4.0,
            sweep_le_deg: 30.0,
            dihedral_deg: 5.0,
            nx: 4,
            ny: 6,
            both_sides: true,
            spacing: Spacing::Uniform,
        };
        let s = w.panel_set().expect("valid wing");
        assert_eq!(s.len(), 48);
        // trapezoid: S = 2 * semispan * (cr + ct)/2 projected with the dihedral factor
        let area = 2.0 * 4.0 * 1.5;
        assert!((s.area() - area).abs() < 1e-9 * area, "{}", s.area());
        for g in &s.geom {
            assert!(g.normal[2] > 0.99);
        }
    }
}
