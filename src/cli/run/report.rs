//! What `podsearch run` (and `podsearch swarm`) print at the end of a run.

use super::RunSummary;
use crate::scenario::Scenario;
use std::path::Path;

fn line(s: &mut String, l: String) {
    s.push_str(&l);
    s.push('\n');
}

/// The lines `podsearch run` prints at the end of a run: what it detected, the stage medians, the strategy and
/// hidden targets (when not the defaults), and the files written into `out`.
pub fn summary_lines(sc: &Scenario, sum: &RunSummary, out: &Path) -> String {
    let mut s = String::new();
    let m = &sum.medians;
    line(&mut s, format!(
        "{}: POS {:.1}% (the detected fraction of the probability of containment) in {:.1} time units ({} iterations, {}, {} x {} grid, {} backend: {})",
        crate::scenario::input::quote(&sc.name),
        sum.detected_fraction * 100.0,
        sum.search_time,
        sum.iterations,
        crate::cli::compare::plural(sc.robots.len(), "robot", "robots"),
        sc.grid.width,
        sc.grid.height,
        sum.backend.kind,
        sum.backend.device,
    ));
    let motion = if sc.motion.is_some() {
        format!("  motion {:.3}", m.motion * 1e3)
    } else {
        String::new()
    };
    line(&mut s, format!(
        "median ms per iteration: labels {:.3}  sampling {:.3}  navfn {:.3}  control {:.3}  sensing {:.3}{motion}  total {:.3}",
        m.labels * 1e3,
        m.sampling * 1e3,
        m.navfn * 1e3,
        m.control * 1e3,
        m.sensing * 1e3,
        m.total * 1e3
    ));
    line(&mut s, format!(
        "{} execution{}: robots busy {:.0}% of the time; median goal overhead {} time units beyond distance / u_max{}",
        sc.params.execution.name(),
        match sc.params.execution {
            crate::Execution::Sync => "",
            crate::Execution::Async => " (an iteration ends when any robot's drive ends, and --fail counts these iterations)",
        },
        sum.utilisation * 100.0,
        sum.goal_overhead_median
            .map_or("-".into(), |o| format!("{o:.2}")),
        if sum.goals_reached < sum.goals_ended {
            format!(
                " ({} of {} drives reached their goal; the others, cut off by max_control_steps, count too)",
                sum.goals_reached, sum.goals_ended
            )
        } else {
            String::new()
        }
    ));
    if let Some(c) = &sum.comm {
        line(&mut s, format!(
            "decentralized: {:.1} messages ({:.0} bytes) per robot and iteration, {} lost, {} dropped as invalid; after {} exchange rounds {} of {} agents' maps equal the simulation's bit for bit",
            c.messages_per_robot_iteration, c.bytes_per_robot_iteration, c.totals.lost,
            c.totals.rejected, c.settle_rounds, c.agents_equal_to_world, c.agents
        ));
    }
    if !sum.hidden_targets.is_empty() || sum.strategy != crate::strategy::BuiltIn::VoronoiMc.name()
    {
        let found = sum
            .hidden_targets
            .iter()
            .filter(|t| t.detected.is_some())
            .count();
        let targets = match sum.hidden_targets.len() {
            0 => String::new(),
            k => format!(
                "; {found} of {k} hidden targets detected (detection times in metrics.json)"
            ),
        };
        line(&mut s, format!("strategy {}{targets}", sum.strategy));
    }
    line(
        &mut s,
        format!(
            "wrote into {}: {}",
            crate::scenario::input::shown(out.display()),
            crate::cli::compare::file_names(&sum.files)
        ),
    );
    s.pop(); // the last newline
    s
}
