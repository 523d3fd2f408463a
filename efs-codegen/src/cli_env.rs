//! `efs-codegen env ...`: replay reference trajectories and roll policies out.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use clap::{Args, Subcommand};
use efs_core::env::{self, Env, EnvOptions, rollout::Rollout};
use efs_core::policy::load_policy;

/// The `env` subcommands.
#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Replay a reference trajectory file and report, per column, the largest deviation.
    ///
    /// Accepts the golden CSV formats of `shared/reference/*/README.md` (Gymnasium
    /// classic control, and the Industrial Benchmark with every random draw recorded).
    /// Every column is expected to match bit for bit on x86-64 Linux with glibc, as both
    /// specifications state; the command exits with status 1 if any value differs.
    Check {
        /// `cartpole`, `acrobot`, `mountaincar` or `industrial-benchmark`.
        #[arg(long)]
        env: String,
        /// The reference CSV file.
        #[arg(long)]
        reference: PathBuf,
    },
    /// Run a policy for a number of episodes and print the return statistics.
    ///
    /// Episode i starts from `reset(seed = S + i)`, so `--seed 0 --episodes 100` are exactly
    /// Gymnasium's `reset(seed=0)` ... `reset(seed=99)`. The Industrial Benchmark's return is
    /// reported as Σ −cost/100 per step (the scale of the paper's tables); pass
    /// `--ib-reward-scale 1` for the simulator's own −cost.
    Rollout(RolloutArgs),
}

/// Options of `env rollout`.
#[derive(Debug, Args)]
pub struct RolloutArgs {
    /// The environment id.
    #[arg(long)]
    pub env: String,
    /// A policy file, or a built-in policy: `random` (pseudo-random actions, a hash of the
    /// observation and the seed), `zero` (Industrial Benchmark: change nothing, action 13),
    /// `heuristic` (CartPole: push right iff θ + 0.5·θ̇ > 0; MountainCar: accelerate along
    /// the velocity; Acrobot: torque along θ̇2; Industrial Benchmark: as `zero`).
    #[arg(long)]
    pub policy: String,
    /// Number of episodes.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Step limit (default: the environment's own; CartPole 500, Acrobot 500,
    /// MountainCar 200, Industrial Benchmark 1000).
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Industrial Benchmark reward factor applied to −cost.
    #[arg(long, default_value_t = 0.01)]
    pub ib_reward_scale: f64,
    /// Industrial Benchmark setpoint p.
    #[arg(long, default_value_t = 50.0)]
    pub ib_setpoint: f64,
    /// Print the statistics and per-episode returns as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs an `env` subcommand.
pub fn run(cmd: EnvCommand) -> Result<()> {
    match cmd {
        EnvCommand::Check { env, reference } => check(&env, &reference),
        EnvCommand::Rollout(args) => rollout(&args),
    }
}

fn check(id: &str, path: &Path) -> Result<()> {
    if !env::ENV_IDS.contains(&id) {
        bail!(
            "unknown environment `{id}` (known: {})",
            env::ENV_IDS.join(", ")
        );
    }
    let exact = if id == env::ib::ID {
        let report = env::ib::reference::replay(path)?;
        print_header();
        for c in &report.columns {
            println!(
                "{:<30} {:>9} {:>9} {:>12.3e} {:>12.3e}  exact",
                c.column, report.rows_compared, c.differing, c.max_abs, c.max_rel
            );
        }
        println!("\n{report}");
        report.is_exact()
    } else {
        let report = env::reference::replay_classic(path)?;
        if report.env_id != id {
            bail!(
                "{}: this is a {} trajectory, not {id}",
                path.display(),
                report.env_id
            );
        }
        print_header();
        for pass in &report.passes {
            for c in &pass.columns {
                let name = format!("{}:{}", pass.pass, c.column);
                println!(
                    "{:<30} {:>9} {:>9} {:>12.3e} {:>12.3e}  exact",
                    name, c.compared, c.mismatches, c.max_abs_dev, c.max_rel_dev
                );
            }
        }
        println!("\n{report}");
        report.is_exact()
    };
    if !exact {
        bail!(
            "{}: the replay deviates from the reference (see above)",
            path.display()
        );
    }
    println!("OK: every value matches bit for bit");
    Ok(())
}

fn print_header() {
    println!(
        "{:<30} {:>9} {:>9} {:>12} {:>12}  tolerance",
        "column", "values", "differing", "max abs", "max rel"
    );
}

/// A deterministic stand-in for random actions: a hash of the observation's bits and the seed.
fn hash_action(obs: &[f64], seed: u64, n: usize) -> usize {
    let mut h = seed ^ 0x9e37_79b9_7f4a_7c15;
    for x in obs {
        h = (h ^ x.to_bits()).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 31;
    }
    (h % n as u64) as usize
}

type PolicyFn = Box<dyn Fn(&[f64]) -> usize + Sync>;

fn builtin(id: &str, name: &str, seed: u64, n_actions: usize) -> Result<Option<PolicyFn>> {
    let f: PolicyFn = match (name, id) {
        ("random", _) => Box::new(move |obs: &[f64]| hash_action(obs, seed, n_actions)),
        ("zero" | "heuristic", "industrial-benchmark") => {
            Box::new(|_: &[f64]| env::ib::NO_CHANGE_ACTION)
        }
        ("zero", _) => {
            bail!("`zero` is the Industrial Benchmark's no-change policy; {id} has no such action")
        }
        ("heuristic", "cartpole") => Box::new(|o: &[f64]| usize::from(o[2] + 0.5 * o[3] > 0.0)),
        ("heuristic", "mountaincar") => Box::new(|o: &[f64]| if o[1] >= 0.0 { 2 } else { 0 }),
        ("heuristic", "acrobot") => Box::new(|o: &[f64]| if o[5] > 0.0 { 2 } else { 0 }),
        _ => return Ok(None),
    };
    Ok(Some(f))
}

fn rollout(a: &RolloutArgs) -> Result<()> {
    let opts = EnvOptions {
        max_steps: a.max_steps,
        ib_reward_scale: a.ib_reward_scale,
        ib_setpoint: a.ib_setpoint,
        ..EnvOptions::default()
    };
    let probe = env::make(&a.env, &opts)?;
    let policy: PolicyFn = match builtin(&a.env, &a.policy, a.seed, probe.n_actions())? {
        Some(f) => f,
        None => {
            let p = load_policy(Path::new(&a.policy))?;
            check_policy_fits(&*probe, p.policy(), &a.policy)?;
            Box::new(move |obs: &[f64]| p.act(obs))
        }
    };
    let result = run_with_progress(&a.env, &opts, &*policy, a.episodes, a.seed)?;
    print_rollout(a, &*probe, &result);
    Ok(())
}

/// Refuses a policy whose observations or actions are not the environment's.
pub fn check_policy_fits(env: &dyn Env, p: &efs_core::policy::Policy, origin: &str) -> Result<()> {
    let obs: Vec<&str> = env.obs_names().to_vec();
    if p.observations.len() != obs.len() {
        bail!(
            "{origin}: the policy reads {} observations ({}), but {} has {} ({})",
            p.observations.len(),
            p.observations.join(", "),
            env.id(),
            obs.len(),
            obs.join(", ")
        );
    }
    if p.actions.len() != env.n_actions() {
        bail!(
            "{origin}: the policy has {} actions, but {} has {}",
            p.actions.len(),
            env.id(),
            env.n_actions()
        );
    }
    Ok(())
}

/// Runs `episodes` episodes in chunks, so a progress bar can follow; the chunking does not
/// change any episode (episode i always starts from seed + i).
pub fn run_with_progress(
    id: &str,
    opts: &EnvOptions,
    policy: &(dyn Fn(&[f64]) -> usize + Sync),
    episodes: usize,
    seed: u64,
) -> Result<Rollout> {
    let bar = indicatif::ProgressBar::new(episodes as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>10} [{bar:40}] {pos}/{len} episodes ({eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message("rollout");
    let make = || env::make(id, opts).expect("options were checked by the probe");
    let chunk = (episodes / 50).max(1);
    let mut all = Rollout {
        seed,
        returns: Vec::with_capacity(episodes),
        lengths: Vec::with_capacity(episodes),
    };
    let mut done = 0;
    while done < episodes {
        let n = chunk.min(episodes - done);
        let part =
            env::rollout::rollout(&make, policy, n, seed + done as u64).with_context(|| {
                format!(
                    "episode seeds {}..{}",
                    seed + done as u64,
                    seed + (done + n) as u64
                )
            })?;
        all.returns.extend(part.returns);
        all.lengths.extend(part.lengths);
        done += n;
        bar.set_position(done as u64);
    }
    bar.finish_and_clear();
    Ok(all)
}

fn print_rollout(a: &RolloutArgs, env: &dyn Env, r: &Rollout) {
    let ib_note = if a.env == env::ib::ID {
        format!(
            "Industrial Benchmark return = Σ reward, reward = −cost × {} (setpoint {})",
            a.ib_reward_scale, a.ib_setpoint
        )
    } else {
        String::new()
    };
    if a.json {
        let v = serde_json::json!({
            "env": a.env,
            "policy": a.policy,
            "episodes": r.episodes(),
            "seed": a.seed,
            "max_steps": env.max_steps(),
            "mean": r.mean_return(),
            "std": r.std_return(),
            "min": r.min_return(),
            "max": r.max_return(),
            "mean_length": r.mean_length(),
            "returns": r.returns,
            "lengths": r.lengths,
            "note": ib_note,
        });
        print!("{}", efs_core::json::to_pretty_string(&v));
        return;
    }
    println!(
        "{} with {}: {} episodes (seeds {} to {}), step limit {}",
        a.env,
        a.policy,
        r.episodes(),
        a.seed,
        (a.seed + r.episodes() as u64).saturating_sub(1),
        env.max_steps()
    );
    println!(
        "return: mean {:.3}, std {:.3}, min {:.3}, max {:.3}; mean length {:.1}",
        r.mean_return(),
        r.std_return(),
        r.min_return(),
        r.max_return(),
        r.mean_length()
    );
    if !ib_note.is_empty() {
        println!("{ib_note}");
    }
}
