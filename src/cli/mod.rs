//! The command line: argument structs (clap) and the function behind each
//! subcommand. `src/main.rs` only parses, sets up logging and dispatches here.

pub mod average;
pub mod compare;
pub mod csa;
pub mod demo;
pub mod export;
pub mod fix_headers;
pub mod inspect;
pub mod landmark_file;
pub mod mapreduce;
pub mod phantom;
pub mod prep;
pub mod run;
pub mod shape;
pub mod skeleton;

use clap::{Args, Parser, Subcommand};

/// rhinomorph — statistical morphometrics of the human nasal airway.
///
/// From the CT scans or label maps of a population, rhinomorph builds a
/// deformable-template average airway (Nejati et al., BMC Medical Imaging
/// 16:55, 2016), measures cross-sectional area per nasal passage, runs
/// Procrustes / PCA shape statistics on the registered control points, writes
/// report figures and tables, and exports the average as a CFD-ready surface.
///
/// All positions are millimetres; scan space is LPS (+x patient left,
/// +y posterior, +z superior); NIfTI and RAS files are converted on read.
#[derive(Debug, Parser)]
#[command(
    name = "rhinomorph",
    version,
    about,
    long_about,
    propagate_version = true
)]
pub struct Cli {
    /// Options every subcommand takes.
    #[command(flatten)]
    pub global: GlobalArgs,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by all subcommands.
#[derive(Debug, Args, Clone)]
pub struct GlobalArgs {
    /// Print only errors (no progress bars, no summaries on stderr).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// More log detail on stderr (-v: debug, -vv: trace).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    /// Largest number of voxels a file may claim before reading is refused
    /// (protects against corrupt or hostile headers).
    #[arg(long, global = true, default_value_t = 1 << 30, value_name = "N")]
    pub max_voxels: u64,
}

impl GlobalArgs {
    /// Reader limits from the options.
    pub fn limits(&self) -> crate::io::ReadLimits {
        crate::io::ReadLimits {
            max_voxels: self.max_voxels,
            ..Default::default()
        }
    }
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Describe a volume or image file: sizes, geometry (LPS mm), type, labels.
    Inspect(inspect::InspectArgs),
    /// Run every stage of a study (prepare → average → csa → export →
    /// shape) for every subject, with a cache under OUT/cache, and write
    /// the report layout (tables, figures, meshes, stacks, run.json).
    Run(run::RunArgs),
    /// One per-subject stage of a study for one subject (`map prepare
    /// --subject ID STUDY.toml`), into the cache of `run` (OUT/cache), for a
    /// workflow engine; `map --list-subjects STUDY.toml` prints the ids.
    Map(mapreduce::MapArgs),
    /// One population stage of a study (average, csa, export, shape) from
    /// the cached maps, or `report`: the output folder of `run`. Fails,
    /// naming the map or reduce to run, when its inputs are not cached.
    Reduce(mapreduce::ReduceArgs),
    /// Run the whole study on the built-in synthetic cohort (no input files
    /// needed) and write the report to reports/demo/.
    Demo(demo::DemoArgs),
    /// The airway mask of one scan on its own grid (1 = airway): labels are
    /// united, CT is thresholded and the air outside the face removed.
    Mask(prep::MaskArgs),
    /// AMS, choana and the mid-sagittal plane of one scan (LPS mm).
    Landmarks(prep::LandmarksArgs),
    /// Coronal cross-sections of one scan in the normalised frame (a 3-D NRRD stack).
    Slice(prep::SliceArgs),
    /// Procrustes shape statistics of landmark data: GPA with sliding
    /// semilandmarks, PCA, Procrustes ANOVA table (geomorph-compatible).
    Shape(shape::ShapeArgs),
    /// Write a synthetic cohort of nasal airways with ground truth (labels,
    /// passage labels, landmarks, features).
    Phantom(phantom::PhantomArgs),
    /// Skeleton of one 2-D binary image (PBM, PNG or 2-D NRRD), same format out.
    Skeleton(skeleton::SkeletonArgs),
    /// The deformable-template average of a study: template, TPS-RPM
    /// registrations, median mask, frequency atlas, overlap vs λ.
    Average(average::AverageArgs),
    /// Cross-sectional area, wetted perimeter and hydraulic diameter per
    /// passage of every subject and of the average; population band; figures.
    Csa(csa::CsaArgs),
    /// The CFD-ready surface of the study's average (or of one subject):
    /// glTF, multi-solid and binary STL with inlet/outlet/wall patches, and
    /// an OpenFOAM snappyHexMesh case.
    Export(export::ExportArgs),
    /// How far the averages of two studies agree (say a CT study and the
    /// label study of the same subjects): Dice per airway class, per slice,
    /// and with one moved along y; tables and figures with --out DIR.
    Compare(compare::CompareArgs),
    /// Give label maps the geometry (spacing, direction, origin) of the CT
    /// image of the same case; the voxels are kept. Reports only unless
    /// --out DIR or --in-place.
    FixHeaders(fix_headers::FixHeadersArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Inspect(a) => inspect::run(&cli.global, a),
        Command::Run(a) => run::run(&cli.global, a),
        Command::Map(a) => mapreduce::run_map(&cli.global, a),
        Command::Reduce(a) => mapreduce::run_reduce(&cli.global, a),
        Command::Demo(a) => demo::run(&cli.global, a),
        Command::Mask(a) => prep::run_mask(&cli.global, a),
        Command::Landmarks(a) => prep::run_landmarks(&cli.global, a),
        Command::Slice(a) => prep::run_slice(&cli.global, a),
        Command::Shape(a) => shape::run(&cli.global, a),
        Command::Phantom(a) => phantom::run(&cli.global, a),
        Command::Skeleton(a) => skeleton::run(&cli.global, a),
        Command::Average(a) => average::run(&cli.global, a),
        Command::Csa(a) => csa::run(&cli.global, a),
        Command::Export(a) => export::run(&cli.global, a),
        Command::Compare(a) => compare::run(&cli.global, a),
        Command::FixHeaders(a) => fix_headers::run(&cli.global, a),
    }
}
