//! Stage `surface`: a CFD-ready closed surface of a slice stack (the
//! average, or any subject), with named inlet, outlet and wall patches.
//!
//! Steps ([`surface_from_stack`]):
//! 0. **Handles** (optional, [`SurfaceParams::remove_handles_mm`]): thin
//!    air bridges and tissue pillars cut on the stack ([`handles`]); kept
//!    only when the genus of the surface falls.
//! 1. **Cut planes.** The inlet plane (anterior) and the outlet plane
//!    (nasopharynx end) are coronal planes on slices of the stack
//!    ([`SurfaceParams::inlet_y_mm`], [`SurfaceParams::outlet_y_mm`]; by
//!    default the stack's ends moved inwards by an inset). Everything in
//!    front of the inlet and behind the outlet is discarded.
//! 2. **Field.** Per-slice signed distance of the airway ([`field`]),
//!    linearly interpolated between slices (shape-based interpolation),
//!    sampled in-plane every [`SurfaceParams::field_step`] pixels.
//! 3. **Iso-surface** in the **true-size aligned frame** (mm; origin AMS,
//!    +x patient left, +y AMS→choana, +z superior; normalised × AMS–choana /
//!    60) by marching cubes with a face-consistent table
//!    ([`cubes::iso_surface_padded`]; marching tetrahedra with
//!    [`SurfaceParams::extractor`]) with the two end slices closed exactly on
//!    their planes: the caps are planar by construction and share their rim
//!    vertices with the wall.
//! 4. **Components**: components smaller than
//!    [`SurfaceParams::min_component_fraction`] of the largest (by |volume|)
//!    are removed and reported; if more than one remains the stack is in
//!    disconnected pieces, an error.
//! 5. **Taubin λ|μ smoothing** ([`smooth`]) with cap vertices held to their
//!    planes, stopping before the enclosed volume changes by more than
//!    [`SurfaceParams::max_volume_change`]. Where smoothing makes triangles
//!    intersect ([`check`]), the vertices of those triangles and their
//!    neighbours are returned to their unsmoothed positions (repeated until
//!    none is left, at most 8 rounds, round r reverting the (r + 1)-ring).
//! 6. **Patches**: cap triangles on the inlet plane are split by side (the
//!    side of the stack's pixel component under them: classes 1 right,
//!    2 left, otherwise the sign of x) into `inlet_right` and `inlet_left`;
//!    cap triangles on the outlet plane are `outlet`; the rest is `wall`.
//! 7. **Decimation** (optional, [`SurfaceParams::target_triangles`]):
//!    quadric edge collapse ([`decimate`]) that keeps the caps on their
//!    planes, the patch rims shared and the mesh a closed 2-manifold
//!    without self-intersections.
//! 8. **Checks** reported ([`SurfaceReport`]): closed, consistently
//!    outward, 2-manifold, self-intersections, genus, volume against the
//!    stack's voxel volume, cap planarity and area against the stack's
//!    cross-section; failures are listed in [`SurfaceReport::defects`] (the
//!    caller refuses to write a defective mesh unless told to).
//!
pub mod check;
pub mod cubes;
pub mod decimate;
pub mod field;
pub mod handles;
pub mod marching;
pub mod smooth;

/// Test input shared by the extractors' tests: the signed-distance field of
/// NasalSeg P001 as [`surface_from_stack`] builds it.
#[cfg(test)]
pub(crate) mod test_field {
    use crate::slice::SliceStack;
    use crate::volume::Geometry;
    use ndarray::Array3;

    /// P001's aligned stack, its cut slices and its full field.
    pub struct P001Field {
        pub stack: SliceStack,
        /// Normalised-frame mm → true mm.
        pub k: f64,
        pub i_in: usize,
        pub i_out: usize,
        /// The field at `field_step` 1.
        pub full: Array3<f64>,
    }

    impl P001Field {
        /// The field sampled every `step` pixels, with its geometry.
        pub fn sampled(&self, step: usize) -> (Array3<f64>, Geometry) {
            let values = self
                .full
                .slice(ndarray::s![..;step, .., ..;step])
                .to_owned();
            let px = self.stack.pixel_mm * self.k * step as f64;
            let origin = [
                self.stack.origin_mm[0] * self.k,
                self.stack.y_mm(self.i_in) * self.k,
                self.stack.origin_mm[2] * self.k,
            ];
            let g =
                Geometry::from_spacing([px, self.stack.spacing_mm * self.k, px], origin).unwrap();
            (values, g)
        }
    }

    /// `None` (with a SKIPPED line) when `../shared` is absent; under
    /// `CI=true` its absence fails.
    pub fn p001() -> Option<P001Field> {
        use crate::align::{Alignment, landmarks};
        use crate::io::{self, ReadLimits};
        use crate::prep::mask::{self, MaskParams};
        use crate::slice::{self, SliceParams};
        use crate::surface::{SurfaceParams, cut_slices, field};
        let root = std::env::var_os("RHINOMORPH_SHARED")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| {
                std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared")
            });
        let path = root.join("data/nasalseg/labels/P001_seg.nrrd");
        if !path.exists() {
            assert!(
                !std::env::var("CI").is_ok_and(|v| v == "true" || v == "1"),
                "CI=true but {} is missing",
                path.display()
            );
            eprintln!("SKIPPED: {} is absent", path.display());
            return None;
        }
        let labels = io::read_volume(&path, &ReadLimits::default())
            .unwrap()
            .to_labels()
            .unwrap();
        let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
        let a = Alignment::from_landmarks(&landmarks::from_label_mask(&m).unwrap(), 60.0).unwrap();
        let stack = slice::slice(&m, &a, &SliceParams::default()).unwrap();
        let p = SurfaceParams::default();
        let k = a.ams_choana_mm / 60.0;
        let (i_in, i_out) = cut_slices(&stack, &p).unwrap();
        let full = field::signed_distance(&stack, i_in, i_out, k, p.distance_clamp_mm);
        Some(P001Field {
            stack,
            k,
            i_in,
            i_out,
            full,
        })
    }
}

use crate::mesh::{MeshError, TriMesh};
use crate::slice::SliceStack;
use crate::volume::Geometry;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Parameters of the CFD surface (the paper has none; these are ours).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceParams {
    /// y of the inlet plane, mm of the normalised frame (negative = in front
    /// of AMS); snapped to the nearest slice. `None`: the stack's anterior
    /// end moved back by `inlet_inset_mm`, and further back to the first
    /// slice that holds both passages.
    pub inlet_y_mm: Option<f64>,
    /// Distance of the default inlet plane behind the stack's first slice,
    /// normalised mm (the first slices hold the closed tip of the vestibule).
    pub inlet_inset_mm: f64,
    /// y of the outlet plane, normalised mm; `None`: the stack's posterior
    /// end moved forward by `outlet_inset_mm`.
    pub outlet_y_mm: Option<f64>,
    /// Distance of the default outlet plane in front of the last slice, normalised mm.
    pub outlet_inset_mm: f64,
    /// Taubin λ (shrinking step, > 0).
    pub taubin_lambda: f64,
    /// Taubin μ (inflating step, < −λ).
    pub taubin_mu: f64,
    /// Number of λ|μ pairs.
    pub taubin_iterations: usize,
    /// Largest relative change of the enclosed volume smoothing may make.
    pub max_volume_change: f64,
    /// Components smaller than this fraction of the largest are removed.
    pub min_component_fraction: f64,
    /// Clamp of the signed distance field, true-size mm.
    pub distance_clamp_mm: f64,
    /// In-plane sampling step of the field, in stack pixels: the signed
    /// distance (computed on the full pixel grid) is taken at every
    /// `field_step`-th pixel in x and z before the iso-surface, which divides
    /// the triangle count by about `field_step²` (1 = every pixel: ~0.35 M
    /// triangles for a real airway at 0.25 mm pixels by marching cubes, ~1 M
    /// by marching tetrahedra; 2 = a third of that, but
    /// features of one or two pixels at odd pixel positions are lost:
    /// NasalSeg P044 measured 1.0 mm from its stack at 2 against 0.55 mm at 1).
    pub field_step: usize,
    /// Decimate the surface to at most this many triangles (quadric edge
    /// collapse, [`decimate`]); `None` = keep the full resolution.
    pub target_triangles: Option<usize>,
    /// Remove handles thinner than this, true-size mm ([`handles`]: thin
    /// air bridges cut, thin tissue pillars filled, on the stack before
    /// meshing); `None` = keep every handle (the genus is reported).
    pub remove_handles_mm: Option<f64>,
    /// Iso-surface algorithm of step 3: `cubes` (marching cubes,
    /// [`cubes`]; ~0.35 M triangles for a real airway at field step 1) or
    /// `tetrahedra` (marching tetrahedra, [`marching`]; ~3× the triangles,
    /// the extractor before issue 13).
    pub extractor: Extractor,
}

/// The iso-surface algorithm of [`SurfaceParams::extractor`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Extractor {
    /// Marching cubes with a face-consistent table ([`cubes`]).
    #[default]
    Cubes,
    /// Marching tetrahedra, 6 per cube ([`marching`]).
    Tetrahedra,
}

impl Extractor {
    /// The iso-surface of `values` at `level` (see [`cubes::iso_surface_padded`]).
    pub fn iso_surface_padded(
        self,
        values: &ndarray::Array3<f64>,
        geometry: &Geometry,
        level: f64,
        pad_fraction: [f64; 3],
    ) -> Result<TriMesh, MeshError> {
        match self {
            Extractor::Cubes => cubes::iso_surface_padded(values, geometry, level, pad_fraction),
            Extractor::Tetrahedra => {
                marching::iso_surface_padded(values, geometry, level, pad_fraction)
            }
        }
    }
}

impl Default for SurfaceParams {
    fn default() -> Self {
        Self {
            inlet_y_mm: None,
            inlet_inset_mm: 2.0,
            outlet_y_mm: None,
            outlet_inset_mm: 1.0,
            taubin_lambda: 0.5,
            taubin_mu: -0.53,
            taubin_iterations: 10,
            max_volume_change: 0.02,
            min_component_fraction: 0.01,
            distance_clamp_mm: 5.0,
            field_step: 1,
            target_triangles: None,
            remove_handles_mm: None,
            extractor: Extractor::Cubes,
        }
    }
}

impl SurfaceParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), SurfaceError> {
        let bad =
            |field: &'static str, message: String| Err(SurfaceError::Param { field, message });
        for (f, v) in [
            ("inlet_y_mm", self.inlet_y_mm),
            ("outlet_y_mm", self.outlet_y_mm),
        ] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return bad(f, format!("{v} must be finite"));
            }
        }
        for (f, v) in [
            ("inlet_inset_mm", self.inlet_inset_mm),
            ("outlet_inset_mm", self.outlet_inset_mm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(f, format!("{v} must be ≥ 0"));
            }
        }
        if !(self.taubin_lambda.is_finite() && self.taubin_lambda > 0.0 && self.taubin_lambda < 1.0)
        {
            return bad(
                "taubin_lambda",
                format!("{} must be in (0, 1)", self.taubin_lambda),
            );
        }
        if !(self.taubin_mu.is_finite()
            && self.taubin_mu < -self.taubin_lambda
            && self.taubin_mu > -1.0)
        {
            return bad(
                "taubin_mu",
                format!(
                    "{} must be in (−1, −λ) = (−1, {})",
                    self.taubin_mu, -self.taubin_lambda
                ),
            );
        }
        if self.taubin_iterations > 1000 {
            return bad(
                "taubin_iterations",
                format!("{} must be ≤ 1000", self.taubin_iterations),
            );
        }
        if !(self.max_volume_change.is_finite() && self.max_volume_change >= 0.0) {
            return bad(
                "max_volume_change",
                format!("{} must be ≥ 0", self.max_volume_change),
            );
        }
        if !(self.min_component_fraction.is_finite()
            && (0.0..1.0).contains(&self.min_component_fraction))
        {
            return bad(
                "min_component_fraction",
                format!("{} must be in [0, 1)", self.min_component_fraction),
            );
        }
        if !(1..=8).contains(&self.field_step) {
            return bad("field_step", format!("{} must be 1 … 8", self.field_step));
        }
        if let Some(t) = self.target_triangles
            && t < 100
        {
            return bad("target_triangles", format!("{t} must be ≥ 100"));
        }
        if let Some(x) = self.remove_handles_mm
            && !(x.is_finite() && x > 0.0)
        {
            return bad("remove_handles_mm", format!("{x} must be > 0"));
        }
        if !(self.distance_clamp_mm.is_finite() && self.distance_clamp_mm > 0.0) {
            return bad(
                "distance_clamp_mm",
                format!("{} must be > 0", self.distance_clamp_mm),
            );
        }
        Ok(())
    }
}

/// Why no surface could be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SurfaceError {
    /// A parameter is out of range.
    #[error("`surface.{field}`: {message}")]
    Param {
        /// Parameter name.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The stack has no airway pixel.
    #[error("the slice stack is empty: {slices} slices and no airway pixel")]
    EmptyStack {
        /// Number of slices.
        slices: usize,
    },
    /// A cut plane lies outside the stack.
    #[error(
        "the {which} plane at y = {y_mm:.2} mm (normalised) is outside the stack, which spans \
         y = {first_mm:.2} … {last_mm:.2} mm"
    )]
    CutOutside {
        /// `inlet` or `outlet`.
        which: &'static str,
        /// Requested y.
        y_mm: f64,
        /// First slice's y.
        first_mm: f64,
        /// Last slice's y.
        last_mm: f64,
    },
    /// The cut planes leave too little between them.
    #[error(
        "the inlet plane (slice {inlet}, y = {inlet_mm:.2} mm) must be at least 2 slices in \
         front of the outlet plane (slice {outlet}, y = {outlet_mm:.2} mm)"
    )]
    CutOrder {
        /// Inlet slice.
        inlet: usize,
        /// Inlet y, normalised mm.
        inlet_mm: f64,
        /// Outlet slice.
        outlet: usize,
        /// Outlet y, normalised mm.
        outlet_mm: f64,
    },
    /// A cut plane cuts no airway (or not a side that must be there).
    #[error("the {which} plane at y = {y_mm:.2} mm (normalised, slice {slice}) cuts {what}")]
    CutMisses {
        /// `inlet` or `outlet`.
        which: &'static str,
        /// y of the plane.
        y_mm: f64,
        /// Slice index.
        slice: usize,
        /// What is missing, e.g. `no airway` or `no right passage`.
        what: String,
    },
    /// More than one large component.
    #[error(
        "the surface is in {} disconnected pieces of {} mm³ (each ≥ {fraction} of the largest): \
         the stack's airway is not one connected region",
        volumes_mm3.len(),
        volumes_mm3.iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>().join(", ")
    )]
    Disconnected {
        /// Volumes of the kept components, mm³.
        volumes_mm3: Vec<f64>,
        /// The size threshold.
        fraction: f64,
    },
    /// Decimation made a degenerate mesh (a bug).
    #[error("decimation: {0}")]
    Decimation(String),
    /// The mesh could not be built.
    #[error("mesh: {0}")]
    Mesh(#[from] MeshError),
}

/// A named part of the surface's boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Patch {
    /// Everything but the caps.
    Wall,
    /// The right nostril's planar cap.
    InletRight,
    /// The left nostril's planar cap.
    InletLeft,
    /// The planar cap at the nasopharynx end.
    Outlet,
}

impl Patch {
    /// Position in [`Patch::ALL`] (the face label of [`decimate`]).
    pub fn index(self) -> u8 {
        match self {
            Patch::Wall => 0,
            Patch::InletRight => 1,
            Patch::InletLeft => 2,
            Patch::Outlet => 3,
        }
    }
}

impl Patch {
    /// All patches in file order.
    pub const ALL: [Patch; 4] = [
        Patch::Wall,
        Patch::InletRight,
        Patch::InletLeft,
        Patch::Outlet,
    ];
    /// The patch's name in every file (`wall`, `inlet_right`, …).
    pub fn name(self) -> &'static str {
        match self {
            Patch::Wall => "wall",
            Patch::InletRight => "inlet_right",
            Patch::InletLeft => "inlet_left",
            Patch::Outlet => "outlet",
        }
    }
}

/// One planar cap, measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CapReport {
    /// The patch.
    pub patch: Patch,
    /// Slice index of the plane in the stack.
    pub slice: usize,
    /// y of the plane, normalised mm.
    pub y_normalised_mm: f64,
    /// y of the plane, true-size mm.
    pub y_mm: f64,
    /// Triangles of the cap.
    pub triangles: usize,
    /// Area of the cap's triangles, true-size mm².
    pub area_mm2: f64,
    /// Airway pixel area of the stack's cross-section on this side, true-size mm².
    pub stack_area_mm2: f64,
    /// Largest distance of a cap vertex from the cap's best-fit plane, mm.
    pub planarity_mm: f64,
}

/// What was made and measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurfaceReport {
    /// True-size mm per normalised mm (AMS–choana / 60).
    pub scale: f64,
    /// AMS–choana distance the stack is shown at, mm.
    pub ams_choana_mm: f64,
    /// Vertices of the final mesh.
    pub vertices: usize,
    /// Triangles of the final mesh.
    pub triangles: usize,
    /// Triangles per patch (file order of [`Patch::ALL`]).
    pub patch_triangles: Vec<(Patch, usize)>,
    /// Volumes of the components removed, mm³.
    pub removed_components_mm3: Vec<f64>,
    /// Enclosed volume of the unsmoothed iso-surface, mm³.
    pub volume_unsmoothed_mm3: f64,
    /// Enclosed volume of the final surface, mm³.
    pub volume_mm3: f64,
    /// Relative volume change by smoothing.
    pub volume_change: f64,
    /// Voxel volume of the stack between the cut planes (trapezoid rule
    /// over the slices, half weight on the two cut slices), mm³.
    pub stack_volume_mm3: f64,
    /// λ|μ pairs applied.
    pub taubin_iterations: usize,
    /// Vertices returned to their unsmoothed position to undo self-intersections.
    pub reverted_vertices: usize,
    /// Triangle pairs found intersecting in the final mesh (faces involved).
    pub self_intersecting_faces: usize,
    /// Edge structure of the final mesh.
    pub topology: crate::mesh::Topology,
    /// Connected components of the final mesh.
    pub components: usize,
    /// Genus (handles) of the final mesh.
    pub genus: Option<u64>,
    /// What decimation did (`None`: not asked for).
    pub decimation: Option<decimate::DecimationReport>,
    /// What handle removal did (`None`: not asked for).
    pub handles: Option<handles::HandleReport>,
    /// The caps.
    pub caps: Vec<CapReport>,
    /// A point deep inside the airway (the deepest pixel of the signed
    /// distance between the cut planes), true-size mm (OpenFOAM's `locationInMesh`).
    pub inside_point_mm: [f64; 3],
    /// Its distance to the stack's airway boundary, mm.
    pub inside_point_depth_mm: f64,
    /// What a CFD mesher would reject (empty = none).
    pub defects: Vec<String>,
    /// Things worth knowing that do not stop the export.
    pub warnings: Vec<String>,
}

/// The surface: mesh (true-size aligned mm), per-face patch, report.
#[derive(Debug, Clone)]
pub struct CfdSurface {
    /// The closed surface.
    pub mesh: TriMesh,
    /// Patch of every triangle of `mesh`.
    pub patches: Vec<Patch>,
    /// Measurements.
    pub report: SurfaceReport,
}

impl CfdSurface {
    /// The triangles of one patch.
    pub fn patch_faces(&self, patch: Patch) -> Vec<[u32; 3]> {
        self.mesh
            .faces()
            .iter()
            .zip(&self.patches)
            .filter(|(_, p)| **p == patch)
            .map(|(f, _)| *f)
            .collect()
    }
}

/// The cut slices (inlet, outlet) the parameters select.
pub fn cut_slices(
    stack: &SliceStack,
    params: &SurfaceParams,
) -> Result<(usize, usize), SurfaceError> {
    let n = stack.len();
    let first = stack.y_mm(0);
    let last = stack.y_mm(n.saturating_sub(1));
    let at = |which: &'static str, y: f64| -> Result<usize, SurfaceError> {
        let i = ((y - first) / stack.spacing_mm).round();
        if !(0.0..=(n as f64 - 1.0)).contains(&i) {
            return Err(SurfaceError::CutOutside {
                which,
                y_mm: y,
                first_mm: first,
                last_mm: last,
            });
        }
        Ok(i as usize)
    };
    let mut inlet = at(
        "inlet",
        params.inlet_y_mm.unwrap_or(first + params.inlet_inset_mm),
    )?;
    let outlet = at(
        "outlet",
        params.outlet_y_mm.unwrap_or(last - params.outlet_inset_mm),
    )?;
    // The default inlet moves back to the first slice that holds both
    // passages (an average whose front slices hold one nostril only); a
    // plane the user set stays where it is and is checked by the caller.
    if params.inlet_y_mm.is_none() {
        let both = |iy: usize| {
            let (comp, sides) = pixel_sides(stack, iy);
            side_pixels(&comp, &sides)
                .iter()
                .all(|&n| n as f64 * stack.pixel_mm * stack.pixel_mm >= MIN_INLET_SIDE_MM2)
        };
        let start = inlet;
        while inlet + 2 < outlet && !both(inlet) {
            inlet += 1;
        }
        if !both(inlet) {
            inlet = start;
        } else if inlet != start {
            tracing::info!(
                "surface: inlet plane moved from y = {:.2} to {:.2} mm (normalised), the first slice with both passages",
                stack.y_mm(start),
                stack.y_mm(inlet)
            );
        }
    }
    if outlet < inlet + 2 {
        return Err(SurfaceError::CutOrder {
            inlet,
            inlet_mm: stack.y_mm(inlet),
            outlet,
            outlet_mm: stack.y_mm(outlet),
        });
    }
    Ok((inlet, outlet))
}

/// The default inlet plane is the first slice (from the inset on) whose
/// right and left passages each cover at least this area (normalised mm²),
/// and a plane the user sets must cut this much of each: a sliver of a few
/// pixels leaves no cap triangle after the iso-surface (the NasalSeg CT
/// study's average on template P029: 0.15 mm² of the right nostril, the
/// glTF writer then failed on an empty `inlet_right`). 1 mm² is 16 pixels
/// of the default 0.25 mm grid; a real nostril's section is 30–100 mm².
pub const MIN_INLET_SIDE_MM2: f64 = 1.0;

/// Pixels of the right and left passages: those of the components that
/// [`pixel_sides`] (`comp`, `sides`) gives each side.
fn side_pixels(comp: &ndarray::Array2<usize>, sides: &[bool]) -> [usize; 2] {
    let mut px = [0usize; 2];
    for &c in comp.iter().filter(|&&c| c != usize::MAX) {
        px[usize::from(!sides[c])] += 1;
    }
    px
}

/// 8-connected airway components of slice `iy`: component per pixel
/// (`usize::MAX` outside) and the side of each component (`true` = right).
fn pixel_sides(stack: &SliceStack, iy: usize) -> (ndarray::Array2<usize>, Vec<bool>) {
    let sl = stack.slice(iy);
    let (nx, nz) = sl.dim();
    let mut comp = ndarray::Array2::from_elem((nx, nz), usize::MAX);
    let mut sides = Vec::new();
    for start in sl.indexed_iter().filter(|(_, c)| **c != 0).map(|(i, _)| i) {
        if comp[start] != usize::MAX {
            continue;
        }
        let id = sides.len();
        let (mut right, mut left, mut sx, mut count) = (0usize, 0usize, 0.0, 0usize);
        let mut todo = vec![start];
        comp[start] = id;
        while let Some((x, z)) = todo.pop() {
            match sl[[x, z]] {
                1 => right += 1,
                2 => left += 1,
                _ => {}
            }
            sx += stack.origin_mm[0] + x as f64 * stack.pixel_mm;
            count += 1;
            for dx in -1i64..=1 {
                for dz in -1i64..=1 {
                    let (a, b) = (x as i64 + dx, z as i64 + dz);
                    if a < 0 || b < 0 || a >= nx as i64 || b >= nz as i64 {
                        continue;
                    }
                    let q = (a as usize, b as usize);
                    if sl[q] != 0 && comp[q] == usize::MAX {
                        comp[q] = id;
                        todo.push(q);
                    }
                }
            }
        }
        sides.push(if right != left {
            right > left
        } else {
            sx / count as f64 <= 0.0
        });
    }
    (comp, sides)
}

/// Largest distance of `points` from their least-squares plane.
pub fn planarity(points: &[[f64; 3]]) -> f64 {
    if points.len() < 3 {
        return 0.0;
    }
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
        .map(|s| s / n);
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = nalgebra::Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        m += d * d.transpose();
    }
    let e = m.symmetric_eigen();
    let k = e.eigenvalues.imin();
    let normal = e.eigenvectors.column(k).into_owned();
    points
        .iter()
        .map(|p| {
            (normal.dot(&nalgebra::Vector3::new(
                p[0] - c[0],
                p[1] - c[1],
                p[2] - c[2],
            )))
            .abs()
        })
        .fold(0.0, f64::max)
}

fn tri_area(v: &[[f64; 3]], t: [u32; 3]) -> f64 {
    let [a, b, c] = t.map(|i| nalgebra::Vector3::from(v[i as usize]));
    0.5 * (b - a).cross(&(c - a)).norm()
}

/// The CFD surface of `stack` (normalised frame) shown at true size
/// `ams_choana_mm` (see the module docs for the steps). With
/// [`SurfaceParams::remove_handles_mm`] the stack is first edited by
/// [`handles::remove_handles`]; when the edited surface's genus is not
/// below the unedited one's (or it cannot be built) the edit is undone
/// (reported, with a warning).
pub fn surface_from_stack(
    stack: &SliceStack,
    ams_choana_mm: f64,
    params: &SurfaceParams,
) -> Result<CfdSurface, SurfaceError> {
    params.validate()?;
    let Some(x) = params.remove_handles_mm else {
        return build(stack, ams_choana_mm, params);
    };
    if !(ams_choana_mm.is_finite() && ams_choana_mm > 0.0) || stack.is_empty() {
        return build(stack, ams_choana_mm, params);
    }
    let k = ams_choana_mm / crate::align::transform::NORMALISED_AMS_CHOANA_MM;
    let (i_in, i_out) = cut_slices(stack, params)?;
    let genus_before = raw_genus(stack, i_in, i_out, k, params)?;
    let size_px = x / k / stack.pixel_mm;
    let along_y = (handles::MAX_EXTENT_FACTOR * x / k / stack.spacing_mm).max(1.0);
    let max_extent = [
        handles::MAX_EXTENT_FACTOR * size_px,
        along_y,
        handles::MAX_EXTENT_FACTOR * size_px,
    ];
    let mut edited = stack.clone();
    let (air, tissue, to_t, to_a, thin) =
        handles::remove_handles(&mut edited.classes, i_in, i_out, size_px, max_extent);
    let mut report = handles::HandleReport {
        max_size_mm: x,
        genus_before,
        genus_after: genus_before,
        air_bridges: air,
        tissue_pillars: tissue,
        voxels_to_tissue: to_t,
        voxels_to_air: to_a,
        thin_components: thin,
        reverted: false,
    };
    let mut s = if air + tissue == 0 {
        build(stack, ams_choana_mm, params)?
    } else {
        match build(&edited, ams_choana_mm, params) {
            Ok(s) if matches!((s.report.genus, genus_before), (Some(a), Some(b)) if a < b) => s,
            other => {
                let why = match other {
                    Ok(s) => format!(
                        "the genus went from {} to {}",
                        genus_before.map_or("?".into(), |g| g.to_string()),
                        s.report.genus.map_or("?".into(), |g| g.to_string())
                    ),
                    Err(e) => e.to_string(),
                };
                let mut s = build(stack, ams_choana_mm, params)?;
                report.reverted = true;
                s.report.warnings.push(format!(
                    "handle removal below {x} mm undone ({air} air bridges, {tissue} tissue \
                     pillars cut): {why}"
                ));
                s
            }
        }
    };
    report.genus_after = s.report.genus;
    s.report.handles = Some(report);
    Ok(s)
}

/// Genus of the largest component of the unsmoothed iso-surface (the
/// topology the finished surface has).
fn raw_genus(
    stack: &SliceStack,
    i_in: usize,
    i_out: usize,
    k: f64,
    params: &SurfaceParams,
) -> Result<Option<u64>, SurfaceError> {
    let full = field::signed_distance(stack, i_in, i_out, k, params.distance_clamp_mm);
    let step = params.field_step;
    let values = full.slice(ndarray::s![..;step, .., ..;step]).to_owned();
    drop(full);
    let p = stack.pixel_mm * k * step as f64;
    let g = Geometry::from_spacing([p, stack.spacing_mm * k, p], [0.0; 3]).map_err(|e| {
        SurfaceError::Param {
            field: "stack",
            message: e.to_string(),
        }
    })?;
    let raw = params
        .extractor
        .iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5])?;
    let (comp, n) = check::components(raw.vertices().len(), raw.faces());
    let mut count = vec![0usize; n];
    for &c in &comp {
        count[c] += 1;
    }
    let big = (0..n).max_by_key(|&c| count[c]).unwrap_or(0);
    let faces: Vec<[u32; 3]> = raw
        .faces()
        .iter()
        .zip(&comp)
        .filter(|(_, c)| **c == big)
        .map(|(f, _)| *f)
        .collect();
    Ok(check::genus(&faces))
}

fn build(
    stack: &SliceStack,
    ams_choana_mm: f64,
    params: &SurfaceParams,
) -> Result<CfdSurface, SurfaceError> {
    if !(ams_choana_mm.is_finite() && ams_choana_mm > 0.0) {
        return Err(SurfaceError::Param {
            field: "ams_choana_mm",
            message: format!("{ams_choana_mm} must be a positive length"),
        });
    }
    if stack.is_empty() || stack.classes.iter().all(|&c| c == 0) {
        return Err(SurfaceError::EmptyStack {
            slices: stack.len(),
        });
    }
    let k = ams_choana_mm / crate::align::transform::NORMALISED_AMS_CHOANA_MM;
    let (i_in, i_out) = cut_slices(stack, params)?;
    let (in_comp, in_sides) = pixel_sides(stack, i_in);
    let (_, out_sides) = pixel_sides(stack, i_out);
    let misses = |which, slice, what: &str| SurfaceError::CutMisses {
        which,
        y_mm: stack.y_mm(slice),
        slice,
        what: what.to_string(),
    };
    if in_sides.is_empty() {
        return Err(misses("inlet", i_in, "no airway"));
    }
    let in_pixels = side_pixels(&in_comp, &in_sides);
    for (n, side) in in_pixels.into_iter().zip(["right", "left"]) {
        if n == 0 {
            return Err(misses("inlet", i_in, &format!("no {side} passage")));
        }
    }
    for (n, side) in in_pixels.into_iter().zip(["right", "left"]) {
        let area = n as f64 * stack.pixel_mm * stack.pixel_mm;
        if area < MIN_INLET_SIDE_MM2 {
            return Err(misses(
                "inlet",
                i_in,
                &format!(
                    "only {area:.2} mm² of the {side} passage (a cap needs {MIN_INLET_SIDE_MM2} mm²)"
                ),
            ));
        }
    }
    if out_sides.is_empty() {
        return Err(misses("outlet", i_out, "no airway"));
    }

    // Field and iso-surface on the slab between the cut planes, true size.
    let full = field::signed_distance(stack, i_in, i_out, k, params.distance_clamp_mm);
    let step = params.field_step;
    let values = full.slice(ndarray::s![..;step, .., ..;step]).to_owned();
    drop(full);
    let p = stack.pixel_mm * k * step as f64;
    let s = stack.spacing_mm * k;
    let origin = [
        stack.origin_mm[0] * k,
        stack.y_mm(i_in) * k,
        stack.origin_mm[2] * k,
    ];
    let g = Geometry::from_spacing([p, s, p], origin).map_err(|e| SurfaceError::Param {
        field: "stack",
        message: e.to_string(),
    })?;
    let raw = params
        .extractor
        .iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5])?;
    let y_in = origin[1];
    let y_out = g
        .index_to_world(nalgebra::Vector3::new(0.0, (i_out - i_in) as f64, 0.0))
        .mm
        .y;

    // Components: keep the large ones, refuse several.
    let (comp, ncomp) = check::components(raw.vertices().len(), raw.faces());
    // Signed volume per component about one reference point (exact for
    // closed components whatever the point).
    let (lo, hi) = raw.bbox();
    let c0 = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
    let mut vols = vec![0.0; ncomp];
    for (t, &c) in raw.faces().iter().zip(&comp) {
        let [a, b, d] = t.map(|i| {
            let v = raw.vertices()[i as usize];
            nalgebra::Vector3::new(v[0] - c0[0], v[1] - c0[1], v[2] - c0[2])
        });
        vols[c] += a.dot(&b.cross(&d)) / 6.0;
    }
    let largest = vols.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let keep: Vec<bool> = vols
        .iter()
        .map(|v| v.abs() >= params.min_component_fraction * largest)
        .collect();
    let kept: Vec<f64> = vols
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(v, _)| *v)
        .collect();
    if kept.len() > 1 {
        return Err(SurfaceError::Disconnected {
            volumes_mm3: kept.iter().map(|v| v.abs()).collect(),
            fraction: params.min_component_fraction,
        });
    }
    let removed: Vec<f64> = vols
        .iter()
        .zip(&keep)
        .filter(|(_, k)| !**k)
        .map(|(v, _)| v.abs())
        .collect();
    let faces: Vec<[u32; 3]> = raw
        .faces()
        .iter()
        .zip(&comp)
        .filter(|(_, c)| keep[**c])
        .map(|(f, _)| *f)
        .collect();
    let unsmoothed = TriMesh::new(raw.vertices().to_vec(), faces)?;

    // Smoothing with the caps held to their planes.
    let tol = 1e-9 * (y_out.abs() + y_in.abs() + 1.0);
    let plane_of: Vec<Option<usize>> = unsmoothed
        .vertices()
        .iter()
        .map(|v| {
            if (v[1] - y_in).abs() <= tol {
                Some(0)
            } else if (v[1] - y_out).abs() <= tol {
                Some(1)
            } else {
                None
            }
        })
        .collect();
    let planes = [y_in, y_out];
    let mut verts: Vec<[f64; 3]> = unsmoothed.vertices().to_vec();
    for (v, pl) in verts.iter_mut().zip(&plane_of) {
        if let Some(k) = pl {
            v[1] = planes[*k];
        }
    }
    let faces = unsmoothed.faces().to_vec();
    let sm = smooth::taubin(
        &mut verts,
        &faces,
        &plane_of,
        &planes,
        params.taubin_lambda,
        params.taubin_mu,
        params.taubin_iterations,
        params.max_volume_change,
    );
    // Undo smoothing where it made triangles intersect.
    let nb = smooth::neighbours(verts.len(), &faces);
    let mut reverted = vec![false; verts.len()];
    let mut hits = check::self_intersecting_faces(&verts, &faces);
    // Round r reverts the (r + 1)-ring around the intersecting triangles:
    // a one-ring revert can leave an unsmoothed vertex facing a smoothed
    // neighbour two rings out (4 triangles of the demo average at
    // field_step 1 after 8 one-ring rounds).
    for round in 0..8 {
        if hits.is_empty() {
            break;
        }
        let mut ring: Vec<u32> = hits.iter().flat_map(|&f| faces[f]).collect();
        ring.sort_unstable();
        ring.dedup();
        for _ in 0..=round {
            let mut grown: Vec<u32> = ring
                .iter()
                .flat_map(|&v| nb[v as usize].iter().copied().chain(std::iter::once(v)))
                .collect();
            grown.sort_unstable();
            grown.dedup();
            ring = grown;
        }
        let mut moved = vec![false; verts.len()];
        for &w in &ring {
            verts[w as usize] = unsmoothed.vertices()[w as usize];
            if let Some(k) = plane_of[w as usize] {
                verts[w as usize][1] = planes[k];
            }
            reverted[w as usize] = true;
            moved[w as usize] = true;
        }
        // Only pairs with a moved triangle can have changed: every other
        // pair was tested clean above (all hit triangles moved).
        let candidates: Vec<usize> = (0..faces.len())
            .filter(|&f| faces[f].iter().any(|&v| moved[v as usize]))
            .collect();
        hits = check::self_intersecting_faces_touching(&verts, &faces, &candidates);
    }
    let mesh = TriMesh::new(verts, faces)?;
    // TriMesh::new keeps the order of used, distinct vertices: smoothing
    // cannot make two vertices coincide exactly in practice; check it.
    let same_count = mesh.vertices().len() == unsmoothed.vertices().len();
    let plane_of: Vec<Option<usize>> = if same_count {
        plane_of
    } else {
        mesh.vertices()
            .iter()
            .map(|v| {
                if v[1] == y_in {
                    Some(0)
                } else if v[1] == y_out {
                    Some(1)
                } else {
                    None
                }
            })
            .collect()
    };

    // Patches.
    let on = |t: &[u32; 3], k: usize| t.iter().all(|&i| plane_of[i as usize] == Some(k));
    let mut patches: Vec<Patch> = mesh
        .faces()
        .iter()
        .map(|t| if on(t, 1) { Patch::Outlet } else { Patch::Wall })
        .collect();
    let inlet_faces: Vec<usize> = (0..mesh.faces().len())
        .filter(|&f| on(&mesh.faces()[f], 0))
        .collect();
    {
        let sub: Vec<[u32; 3]> = inlet_faces.iter().map(|&f| mesh.faces()[f]).collect();
        let (cc, ncc) = check::components(mesh.vertices().len(), &sub);
        // Vote of the pixel component sides under each cap component's triangles.
        let mut votes = vec![(0usize, 0usize, 0.0f64); ncc];
        for (j, &f) in inlet_faces.iter().enumerate() {
            let t = mesh.faces()[f];
            let c = t
                .map(|i| mesh.vertices()[i as usize])
                .iter()
                .fold([0.0; 3], |a, v| {
                    [a[0] + v[0] / 3.0, a[1] + v[1] / 3.0, a[2] + v[2] / 3.0]
                });
            let ix = ((c[0] / k - stack.origin_mm[0]) / stack.pixel_mm).round();
            let iz = ((c[2] / k - stack.origin_mm[2]) / stack.pixel_mm).round();
            let e = &mut votes[cc[j]];
            e.2 += c[0];
            if ix >= 0.0 && iz >= 0.0 {
                if let Some(&pc) = in_comp.get([ix as usize, iz as usize]) {
                    if pc != usize::MAX {
                        if in_sides[pc] {
                            e.0 += 1;
                        } else {
                            e.1 += 1;
                        }
                    }
                }
            }
        }
        for (j, &f) in inlet_faces.iter().enumerate() {
            let (r, l, sx) = votes[cc[j]];
            let right = if r != l { r > l } else { sx <= 0.0 };
            patches[f] = if right {
                Patch::InletRight
            } else {
                Patch::InletLeft
            };
        }
    }

    // Decimation.
    let mut decimation = None;
    let (mesh, patches, hits) = match params.target_triangles {
        Some(target) if target < mesh.faces().len() => {
            let labels: Vec<u8> = patches.iter().map(|p| p.index()).collect();
            let d = decimate::decimate(
                mesh.vertices(),
                mesh.faces(),
                &labels,
                &plane_of,
                &planes,
                Patch::Wall.index(),
                target,
            );
            let m = TriMesh::new(d.vertices, d.faces)?;
            if m.faces().len() != d.labels.len() {
                return Err(SurfaceError::Decimation(format!(
                    "{} of {} triangles were degenerate",
                    d.labels.len() - m.faces().len(),
                    d.labels.len()
                )));
            }
            decimation = Some(d.report);
            let patches: Vec<Patch> = d.labels.iter().map(|&l| Patch::ALL[l as usize]).collect();
            (m, patches, d.self_intersecting)
        }
        _ => (mesh, patches, hits),
    };

    // Cap reports.
    let px_area = (stack.pixel_mm * k).powi(2);
    let mut caps = Vec::new();
    for (patch, slice, stack_area) in [
        (Patch::InletRight, i_in, in_pixels[0] as f64 * px_area),
        (Patch::InletLeft, i_in, in_pixels[1] as f64 * px_area),
        (Patch::Outlet, i_out, stack.area_mm2(i_out) * k * k),
    ] {
        let fs: Vec<[u32; 3]> = mesh
            .faces()
            .iter()
            .zip(&patches)
            .filter(|(_, p)| **p == patch)
            .map(|(f, _)| *f)
            .collect();
        let mut pts: Vec<[f64; 3]> = fs
            .iter()
            .flatten()
            .map(|&i| mesh.vertices()[i as usize])
            .collect();
        pts.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        pts.dedup();
        caps.push(CapReport {
            patch,
            slice,
            y_normalised_mm: stack.y_mm(slice),
            y_mm: if slice == i_in { y_in } else { y_out },
            triangles: fs.len(),
            area_mm2: fs.iter().map(|&t| tri_area(mesh.vertices(), t)).sum(),
            stack_area_mm2: stack_area,
            planarity_mm: planarity(&pts),
        });
    }

    // Stack volume between the planes (trapezoid rule).
    let stack_volume_mm3: f64 = (i_in..=i_out)
        .map(|i| {
            let w = if i == i_in || i == i_out { 0.5 } else { 1.0 };
            w * stack.area_mm2(i) * k * k * s
        })
        .sum();
    // Deepest point between the planes.
    let mut best = (f64::NEG_INFINITY, [0usize; 3]);
    for ((ix, iy, iz), &v) in values.indexed_iter() {
        if iy > 0 && iy + i_in < i_out && v > best.0 {
            best = (v, [ix, iy, iz]);
        }
    }
    let inside = g
        .index_to_world(nalgebra::Vector3::new(
            best.1[0] as f64,
            best.1[1] as f64,
            best.1[2] as f64,
        ))
        .mm;

    let topology = mesh.topology();
    let (_, components) = check::components(mesh.vertices().len(), mesh.faces());
    let volume = mesh.signed_volume().0;
    let v_unsmoothed = unsmoothed.signed_volume().0;
    let mut defects = Vec::new();
    if !topology.closed {
        defects.push(format!(
            "not closed: {} boundary and {} non-manifold edges",
            topology.boundary_edges, topology.non_manifold_edges
        ));
    }
    if !topology.consistently_oriented {
        defects.push(format!(
            "{} inconsistently oriented edges",
            topology.inconsistent_edges
        ));
    }
    if volume <= 0.0 {
        defects.push(format!(
            "normals point inwards (signed volume {volume:.1} mm³)"
        ));
    }
    if components != 1 {
        defects.push(format!("{components} connected components"));
    }
    if !hits.is_empty() {
        defects.push(format!("{} self-intersecting triangles", hits.len()));
    }
    for c in caps.iter().filter(|c| c.triangles == 0) {
        defects.push(format!(
            "the {} patch has no triangle (the stack's section there: {:.2} mm²)",
            c.patch.name(),
            c.stack_area_mm2
        ));
    }
    let mut warnings = Vec::new();
    let dv = volume / stack_volume_mm3 - 1.0;
    if dv.abs() > 0.03 {
        warnings.push(format!(
            "the enclosed volume {volume:.0} mm³ differs from the stack's voxel volume \
             {stack_volume_mm3:.0} mm³ by {:.1} %",
            100.0 * dv
        ));
    }
    for c in &caps {
        let d = c.area_mm2 / c.stack_area_mm2 - 1.0;
        if d.is_nan() || d.abs() > 0.05 {
            warnings.push(format!(
                "{} cap area {:.2} mm² differs from the stack's cross-section {:.2} mm² by {:.1} %",
                c.patch.name(),
                c.area_mm2,
                c.stack_area_mm2,
                100.0 * d
            ));
        }
    }
    let patch_triangles = Patch::ALL
        .iter()
        .map(|&pa| (pa, patches.iter().filter(|&&q| q == pa).count()))
        .collect();
    let report = SurfaceReport {
        scale: k,
        ams_choana_mm,
        vertices: mesh.vertices().len(),
        triangles: mesh.faces().len(),
        patch_triangles,
        removed_components_mm3: removed,
        volume_unsmoothed_mm3: v_unsmoothed,
        volume_mm3: volume,
        volume_change: volume / v_unsmoothed - 1.0,
        stack_volume_mm3,
        taubin_iterations: sm.iterations,
        reverted_vertices: reverted.iter().filter(|&&r| r).count(),
        self_intersecting_faces: hits.len(),
        topology,
        components,
        genus: if components == 1 && topology.closed {
            check::genus(mesh.faces())
        } else {
            None
        },
        decimation,
        handles: None,
        caps,
        inside_point_mm: [inside.x, inside.y, inside.z],
        inside_point_depth_mm: best.0,
        defects,
        warnings,
    };
    Ok(CfdSurface {
        mesh,
        patches,
        report,
    })
}

#[cfg(test)]
mod inlet_tests {
    use super::*;
    use ndarray::Array3;

    /// 12 slices (1 mm apart, y −2…9) with a right passage (x < 0) in every
    /// slice and a left one from slice 4 on.
    fn one_nostril_in_front() -> SliceStack {
        let mut c = Array3::<u8>::zeros((11, 12, 5));
        for iy in 0..12 {
            c[[2, iy, 2]] = 1;
            if iy >= 4 {
                c[[8, iy, 2]] = 2;
            }
        }
        SliceStack {
            classes: c,
            origin_mm: [-5.0, -2.0, -2.0],
            pixel_mm: 1.0,
            spacing_mm: 1.0,
            clipped_voxels: 0,
        }
    }

    #[test]
    fn the_default_inlet_moves_back_to_the_first_slice_with_both_passages() {
        let stack = one_nostril_in_front();
        let (i_in, i_out) = cut_slices(&stack, &SurfaceParams::default()).unwrap();
        assert_eq!(
            i_in, 4,
            "inset 2 mm gives slice 2, which holds the right passage only"
        );
        assert!(i_out > i_in + 2);
        // A plane the user put there stays and is refused by the surface.
        let p = SurfaceParams {
            inlet_y_mm: Some(0.0),
            ..Default::default()
        };
        assert_eq!(cut_slices(&stack, &p).unwrap().0, 2);
        let e = surface_from_stack(&stack, 60.0, &p).unwrap_err();
        assert!(e.to_string().contains("cuts no left passage"), "{e}");
    }

    #[test]
    fn a_sliver_of_a_nostril_is_not_an_inlet() {
        // 0.25 mm pixels: the right passage a 6 × 6 block (2.25 mm²) in every
        // slice; the left one 2 pixels (0.125 mm²) in slices 2 and 3, a
        // 6 × 6 block from slice 4 on.
        let mut c = Array3::<u8>::zeros((40, 12, 20));
        for iy in 0..12 {
            c.slice_mut(ndarray::s![5..11, iy, 7..13]).fill(1);
            if iy >= 4 {
                c.slice_mut(ndarray::s![29..35, iy, 7..13]).fill(2);
            } else if iy >= 2 {
                c.slice_mut(ndarray::s![30..32, iy, 9..10]).fill(2);
            }
        }
        let stack = SliceStack {
            classes: c,
            origin_mm: [-4.875, -2.0, -2.0],
            pixel_mm: 0.25,
            spacing_mm: 1.0,
            clipped_voxels: 0,
        };
        let (comp, sides) = pixel_sides(&stack, 2);
        assert_eq!(side_pixels(&comp, &sides), [36, 2], "2.25 and 0.125 mm²");
        assert_eq!(cut_slices(&stack, &SurfaceParams::default()).unwrap().0, 4);
        let p = SurfaceParams {
            inlet_y_mm: Some(0.0),
            ..Default::default()
        };
        let e = surface_from_stack(&stack, 60.0, &p).unwrap_err();
        assert!(
            e.to_string()
                .contains("cuts only 0.12 mm² of the left passage (a cap needs 1 mm²)"),
            "{e}"
        );
    }
}
