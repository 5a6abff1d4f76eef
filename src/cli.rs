//! The command line's arguments (clap): the subcommands and their flags, which `main` parses
//! and the subcommands' modules read.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "flexmb",
    version,
    about = "Maneuvering and control of flexible multibody systems"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Which problem of the paper to solve.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Solution {
    /// The zero-order (rigid-body maneuver) problem, eqs. (30)-(58).
    Zero,
    /// Zero plus first order, eqs. (30)-(79) (the first order: (35)-(41), (59)-(79)).
    Perturbed,
    /// The full nonlinear equations (18)-(28).
    Nonlinear,
}

/// `--control on|off`.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ControlArg {
    On,
    Off,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum IntegratorArg {
    /// Classical fixed-step Runge-Kutta 4 (step `--dt`).
    Rk4,
    /// Adaptive Dormand-Prince 5(4) (tolerance `--rtol`).
    Dp45,
    /// Adaptive Dormand-Prince 8(5,3), DOP853 (tolerance `--rtol`).
    Dop853,
    /// Implicit, L-stable TR-BDF2 for stiff scenes (tolerance `--rtol`; Newton iterations).
    #[value(name = "trbdf2")]
    TrBdf2,
    /// Implicit, L-stable ESDIRK4(3)6L[2]SA of order 4 for stiff scenes at tighter tolerances
    /// (tolerance `--rtol`; Newton iterations).
    #[value(name = "esdirk4")]
    Esdirk4,
    /// Exponential time differencing RK4 (Cox & Matthews), fixed step `--dt`: the linear part
    /// at the start is integrated exactly, so the step need not resolve the elastic modes.
    #[value(name = "etdrk4")]
    Etdrk4,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum FirstOrderArg {
    /// Eq. (59) as written.
    Paper,
    /// Every body keeps its own rotation perturbation.
    FreeJoint,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum CompareArg {
    /// The full nonlinear model, eqs. (18)-(28).
    Nonlinear,
}

/// `--path generated|generic`.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum PathArg {
    /// The run-time sized reference implementation in flexmb-runtime.
    Generic,
    /// The code generated at build time for the model (models/*.toml).
    Generated,
}

#[derive(Subcommand)]
pub enum Command {
    /// Simulate a model and write states.csv and plots into the output directory.
    Simulate(SimulateArgs),
    /// Nanoseconds per right-hand side on the generated and the generic path, and their ratio.
    Bench {
        /// Model file (TOML) with generated code (one in models/).
        model: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Right-hand-side calls per timed batch on the generated path (generic: 1/20 of it).
        #[arg(long, default_value_t = 20000)]
        reps: usize,
    },
    /// Work-precision report: every integrator over a sweep of tolerances (RK4: steps) against
    /// a tight DOP853 reference; writes work_precision.csv, .png and .svg.
    Report(ReportArgs),
    /// Feedback comparison on a model with `[control.lqr]`: actuators off, direct velocity
    /// feedback, LQR, LQR with disturbance feedforward, at the same force limit; elastic energy
    /// (control_energy.csv, elastic_energy.png/.svg) and the design's closed-loop eigenvalues.
    Control(ControlArgs),
    /// Minimum-time bang-bang maneuver of the model's `[maneuver]` (zero-order problem), checked
    /// by Pontryagin's conditions; a smoothed profile of the same duration; the residual
    /// vibration of both in the nonlinear model. Writes DIR/maneuver.toml and a summary.
    Design(DesignArgs),
    /// Many runs of one model with numbers drawn or gridded by a sweep file's `[[vary]]`, on all
    /// cores and on the generated path where the build has the model's structure; writes
    /// DIR/runs.csv.
    Sweep(SweepArgs),
    /// An FMI 2.0 co-simulation FMU of a model's solution (RK4 at --dt), DIR/<model name>.fmu:
    /// inputs the torquers' torques and the actuators' forces, outputs the states.csv columns,
    /// parameters the model file's numbers.
    Fmu(FmuArgs),
    /// Validate a model file and print a summary of its bodies.
    Check {
        /// Model file (TOML).
        model: PathBuf,
    },
}

#[derive(clap::Args, Debug)]
pub struct SimulateArgs {
    /// Model file (TOML), e.g. models/three_beam.toml.
    pub model: PathBuf,
    /// Which solution to compute.
    #[arg(long, value_enum, default_value_t = Solution::Zero)]
    pub solution: Solution,
    /// Which implementation steps it: `generic` (run-time sized, the reference) or `generated`
    /// (specialized at build time for each model in models/; every solution). Default: the
    /// generated code when this build has it for the model file as it is now, else the generic
    /// path; the summary says which, and why.
    #[arg(long, value_enum)]
    pub path: Option<PathArg>,
    /// Run the actuators' feedback law or not (default: the model file's `[control] enabled`).
    #[arg(long, value_enum)]
    pub control: Option<ControlArg>,
    /// Do not also run the other control setting for comparison (perturbed and nonlinear
    /// solutions of a model with a feedback law).
    #[arg(long)]
    pub no_compare_control: bool,
    /// First-order synthesis of `--solution perturbed`: `paper` (eq. 59, joint-angle
    /// perturbations held at zero) or `free-joint` (default: the model file's, else `paper`).
    #[arg(long, value_enum)]
    pub first_order: Option<FirstOrderArg>,
    /// With `--solution perturbed`: also run the full nonlinear model and report the largest
    /// difference per body (angles, tip position, elastic coordinates).
    #[arg(long, value_enum)]
    pub compare: Option<CompareArg>,
    /// Multiplies the maneuver torque of every torquer (> 0).
    #[arg(long, allow_negative_numbers = true)]
    pub torque_scale: Option<f64>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Integrator (default: the model file's, else dp45).
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// Relative tolerance of adaptive integrators (default: the model file's, else 1e-8).
    #[arg(long, allow_negative_numbers = true)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of adaptive integrators (default: the model file's, else rtol * 1e-2).
    #[arg(long, allow_negative_numbers = true)]
    pub atol: Option<f64>,
    /// Step of fixed-step integrators, s (default: the model file's, else output_step / 10).
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// ETDRK4 only: form its linear part again every this many steps, at the step's start
    /// (default: once, at t = 0). For a scene whose stiff modes move with the maneuver: each
    /// refresh costs one Jacobian and one set of matrix functions.
    #[arg(long, allow_negative_numbers = true)]
    pub relinearize: Option<i64>,
    /// End time, s (default: the model file's).
    #[arg(long, allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Skip the pictures (states.csv only).
    #[arg(long)]
    pub no_plots: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `flexmb report --path generic|generated|both`.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ReportPath {
    Generic,
    Generated,
    /// Both paths in one report (one series per integrator and path).
    Both,
}

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Model file (TOML), e.g. models/three_beam.toml.
    pub model: PathBuf,
    /// Which solution to integrate (perturbed: its integrated state [x0; x1], the model's
    /// first-order form). Not with `--perturbation`, which runs both first-order forms and the
    /// nonlinear model.
    #[arg(long, value_enum, default_value_t = Solution::Nonlinear, conflicts_with = "perturbation")]
    pub solution: Solution,
    /// Which implementation steps the sweep (the reference runs on the first one). Default: the
    /// generated code when this build has it for the model file as it is now, else the generic
    /// path (the report says which, and why).
    #[arg(long, value_enum)]
    pub path: Option<ReportPath>,
    /// End time, s (default: the model file's).
    #[arg(long, allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Instead of the work-precision sweep: the perturbation solution (both first-order forms)
    /// against the nonlinear one as the maneuver torque grows, `DIR/perturbation_vs_torque.csv`
    /// and its diagrams (default `--t-end` 2.5 s).
    #[arg(long)]
    pub perturbation: bool,
    /// The torque scales of `--perturbation` (only with it), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 20.0], requires = "perturbation")]
    pub torque_scales: Vec<f64>,
}

#[derive(clap::Args, Debug)]
pub struct ControlArgs {
    /// Model file with `[control] law = "lqr"` and `[control.lqr]`, e.g. models/control/three_beam_lqr.toml.
    pub model: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// End time, s (default: the model file's).
    #[arg(long, allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Relative tolerance of every case's integrator (default: the model file's `rtol`); rerun
    /// with a smaller one to see how much of a difference between laws is the integrator's.
    #[arg(long, allow_negative_numbers = true)]
    pub rtol: Option<f64>,
    /// Also run the nonlinear model with direct velocity feedback, with LQR + feedforward and
    /// with LQR + feedforward on the observer's estimate.
    #[arg(long)]
    pub nonlinear: bool,
    /// Also design the LQR at each of these force weights `r` (comma-separated, e.g.
    /// 0.01,0.1,0.3,1,10) and print the strain energy each leaves on the design's table, at the
    /// model's force limit (the counterpart of the DVF gain sweep).
    #[arg(long, value_delimiter = ',')]
    pub r_sweep: Vec<f64>,
    /// Print nothing but errors and the results.
    #[arg(long, short)]
    pub quiet: bool,
    /// Which code runs the perturbed and nonlinear cases: `generated` (the model's generated
    /// scenes; an error when this build has none for the file as it is now) or `generic`.
    /// Default: the generated scenes when the build has them, else the generic path, and the
    /// output says why. The designs and the runs on the design's table are the same on both.
    #[arg(long, value_enum)]
    pub path: Option<PathArg>,
}

#[derive(clap::Args, Debug)]
pub struct DesignArgs {
    /// Model file (TOML) with a `[maneuver]` section and a `max_torque` on the torquer.
    pub model: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Which implementation shoots (the zero-order equations of the design) and runs the
    /// nonlinear residual-vibration comparison: `generated` (an error when this build has no
    /// generated code for the file as it is now) or `generic`. Default: the generated code
    /// when the build has it, else the generic path, saying so in summary.txt.
    #[arg(long, value_enum)]
    pub path: Option<PathArg>,
    /// Seconds simulated after the maneuver ends, for the residual vibration.
    #[arg(long, default_value_t = 6.0, allow_negative_numbers = true)]
    pub after: f64,
    /// Ramp of the smoothed profile as a fraction of the shortest bang-bang piece (0.125 to 0.5).
    #[arg(long, default_value_t = 0.5)]
    pub ramp_fraction: f64,
    /// Skip the nonlinear residual-vibration runs.
    #[arg(long)]
    pub no_vibration: bool,
}

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// The sweep (TOML): `runs`, `seed`, `solution`, `control`, the run settings and one
    /// `[[vary]]` per number (docs/cli.md, "sweep").
    #[arg(long)]
    pub spec: PathBuf,
    /// Output directory (summary.csv; with --states, run_NNNN/states.csv).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write each run's states.csv.
    #[arg(long)]
    pub states: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(clap::Args, Debug)]
pub struct FmuArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Which solution the FMU steps.
    #[arg(long, value_enum, default_value_t = Solution::Nonlinear)]
    pub solution: Solution,
    /// RK4's step (s); each communication step is stepped in substeps of at most this.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    pub dt: f64,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}
