//! `arm-model`: inspect an arm model at one joint state.
//!
//! ```text
//! arm-model --urdf config/arms/ur5.urdf --tip tool0 --q 0,-1.57,1.57,0,1.57,0 --json
//! arm-model --arm config/arms/puma560.toml --q 0,0.5,-0.5,0,0.3,0 --qd 0.1,0,0,0,0,0
//! ```
//! Prints the tip pose, Jacobian, mass matrix, gravity and Coriolis torques and the
//! task-space inertia Λ (null when the Jacobian is singular). Gravity is
//! (0, 0, −9.81) m/s² in the base frame. Any error is one line on stderr, exit code 2.

use std::path::PathBuf;
use std::process::ExitCode;

use arm_dynamics::{ArmDynamics, ArmModel, load_dh_file, load_urdf_file};
use clap::{ArgGroup, Parser};
use nalgebra::{DMatrix, Matrix3};
use serde_json::{Value, json};

#[derive(Parser, Debug)]
#[command(
    name = "arm-model",
    about = "Inspect an arm model: pose, J, M, g, c, Λ at one joint state"
)]
#[command(group(ArgGroup::new("source").required(true).args(["urdf", "arm"])))]
struct Cli {
    /// URDF file of the arm (needs --tip).
    #[arg(long, value_name = "FILE", requires = "tip")]
    urdf: Option<PathBuf>,
    /// DH table in TOML (config/arms/*.toml).
    #[arg(long, value_name = "FILE")]
    arm: Option<PathBuf>,
    /// Tip link of the URDF chain.
    #[arg(long, value_name = "LINK")]
    tip: Option<String>,
    /// Base link of the URDF chain (default: the root link).
    #[arg(long, value_name = "LINK")]
    base: Option<String>,
    /// Joint positions, comma-separated (rad or m).
    #[arg(long, value_name = "a,b,…", allow_hyphen_values = true)]
    q: String,
    /// Joint velocities, comma-separated (default zero).
    #[arg(long, value_name = "a,b,…", allow_hyphen_values = true)]
    qd: Option<String>,
    /// Print one JSON object instead of a readable report.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => {
            // --help / --version
            print!("{e}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // clap spreads one error over several lines before its usage block;
            // fold them into one.
            let text = e.to_string();
            let line = text
                .lines()
                .map(str::trim)
                .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more"))
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join(" ");
            eprintln!("arm-model: {}", line.trim_start_matches("error: "));
            return ExitCode::from(2);
        }
    };
    match run(&cli) {
        Ok(out) => {
            println!("{out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("arm-model: {e}");
            ExitCode::from(2)
        }
    }
}

/// Why the tool could not report (all bad input: exit code 2).
#[derive(Debug, thiserror::Error)]
enum ToolError {
    /// Options that do not go together.
    #[error("{0}")]
    Usage(&'static str),
    /// A joint list that does not parse or does not fit the arm.
    #[error("{flag}: {reason}")]
    List {
        /// `--q` or `--qd`.
        flag: &'static str,
        /// Why.
        reason: String,
    },
    /// The model file.
    #[error(transparent)]
    Load(#[from] arm_dynamics::LoadError),
    /// The joint state.
    #[error(transparent)]
    State(#[from] arm_dynamics::StateError),
}

fn run(cli: &Cli) -> Result<String, ToolError> {
    let model: ArmModel = match (&cli.urdf, &cli.arm) {
        (Some(f), _) => load_urdf_file(
            f,
            cli.base.as_deref(),
            cli.tip.as_deref().unwrap_or_default(),
        ),
        (None, Some(f)) => {
            if cli.tip.is_some() || cli.base.is_some() {
                return Err(ToolError::Usage("--tip and --base apply to --urdf only"));
            }
            load_dh_file(f)
        }
        (None, None) => unreachable!("clap requires one source"),
    }?;
    let n = model.dof();
    let q = parse_list("--q", &cli.q, n, &model.name)?;
    let qd = match &cli.qd {
        Some(s) => parse_list("--qd", s, n, &model.name)?,
        None => vec![0.0; n],
    };
    let mut arm = ArmDynamics::new(model);
    arm.update(&q, &qd)?;
    Ok(if cli.json {
        report_json(&arm).to_string()
    } else {
        report_text(&arm)
    })
}

fn parse_list(flag: &'static str, s: &str, n: usize, name: &str) -> Result<Vec<f64>, ToolError> {
    let list = |reason: String| ToolError::List { flag, reason };
    let values = s
        .split(',')
        .map(|t| {
            let t = t.trim();
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| list(format!("`{t}` is not a finite number")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if values.len() != n {
        return Err(list(format!(
            "{name} has {n} joints, got {} values",
            values.len()
        )));
    }
    Ok(values)
}

fn rows(m: &DMatrix<f64>) -> Value {
    Value::from(
        (0..m.nrows())
            .map(|r| m.row(r).iter().copied().collect::<Vec<f64>>())
            .collect::<Vec<_>>(),
    )
}

fn report_json(arm: &ArmDynamics) -> Value {
    let pose = arm.tip_pose();
    let r: Matrix3<f64> = *pose.rotation.to_rotation_matrix().matrix();
    let dense = |m: DMatrix<f64>| rows(&m);
    let jac = DMatrix::from_iterator(6, arm.dof(), arm.jacobian().iter().copied());
    json!({
        "dof": arm.dof(),
        "pose": {
            "position": pose.translation.vector.as_slice(),
            "rotation": dense(DMatrix::from_iterator(3, 3, r.iter().copied())),
        },
        "jacobian": dense(jac),
        "mass_matrix": dense(arm.mass_matrix().clone()),
        "gravity": arm.gravity_torques().as_slice(),
        "coriolis": arm.coriolis_torques().as_slice(),
        "lambda": arm.task_space().ok().map(|t| {
            dense(DMatrix::from_iterator(6, 6, t.lambda.iter().copied()))
        }),
    })
}

fn matrix_text(title: &str, m: &DMatrix<f64>) -> String {
    let mut s = format!("{title}\n");
    for r in 0..m.nrows() {
        let cells: Vec<String> = m.row(r).iter().map(|v| format!("{v:>11.5}")).collect();
        s += &format!("  {}\n", cells.join(" "));
    }
    s
}

fn report_text(arm: &ArmDynamics) -> String {
    let pose = arm.tip_pose();
    let r: Matrix3<f64> = *pose.rotation.to_rotation_matrix().matrix();
    let p = pose.translation.vector;
    let vector = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:>11.5}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut s = format!(
        "{} ({} joints), gravity (0, 0, -9.81) m/s² in the base frame\n\n",
        arm.model().name,
        arm.dof()
    );
    s += &format!("tip position [m]\n  {}\n", vector(p.as_slice()));
    s += &matrix_text(
        "tip rotation (columns: tip x, y, z in base axes)",
        &DMatrix::from_iterator(3, 3, r.iter().copied()),
    );
    s += &matrix_text(
        "\njacobian J (rows vx vy vz wx wy wz)",
        &DMatrix::from_iterator(6, arm.dof(), arm.jacobian().iter().copied()),
    );
    s += &matrix_text("\nmass matrix M [kg·m²]", arm.mass_matrix());
    s += &format!(
        "\ngravity torques g [N·m]\n  {}\n",
        vector(arm.gravity_torques().as_slice())
    );
    s += &format!(
        "\ncoriolis torques c [N·m]\n  {}\n",
        vector(arm.coriolis_torques().as_slice())
    );
    match arm.task_space() {
        Ok(t) => {
            s += &matrix_text(
                "\ntask-space inertia Λ",
                &DMatrix::from_iterator(6, 6, t.lambda.iter().copied()),
            );
            s += &format!("\ntask-space bias μ\n  {}", vector(t.mu.as_slice()));
        }
        Err(e) => s += &format!("\ntask-space inertia Λ: none ({e})"),
    }
    s
}
