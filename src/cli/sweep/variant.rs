//! A compare entry ([`Variant`]): a strategy's name, optionally with the execution and the
//! partition it runs with, so that one table holds, say, the paper's `voronoi-mc` in
//! synchronous execution next to `voronoi-rate@async`.

use crate::error::{Error, Result};
use crate::params::{Coordination, Execution, Partition, Value};
use crate::Scenario;

/// A strategy entry `NAME[@MODE[+MODE]]`: `NAME` a registered strategy, each `MODE` one of
/// [`Execution::NAMES`] (`search.execution`), [`Partition::NAMES`] (`search.partition`) or
/// [`Coordination::NAMES`] (`search.coordination`, e.g. `voronoi-mc@decentralized`),
/// each parameter at most once: `voronoi-rate@async`, `voronoi-mc@async+geodesic`. The modes
/// override the scenario's (and `compare --execution`/`--partition`) for this entry's runs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Variant<'a> {
    /// The strategy's name.
    pub strategy: &'a str,
    /// `(parameter, value)` per mode, in the order given.
    pub modes: Vec<(&'static str, &'static str)>,
}

impl<'a> Variant<'a> {
    /// Parses an entry; the message says what is wrong and what is valid.
    pub fn parse(entry: &'a str) -> std::result::Result<Variant<'a>, String> {
        let (strategy, modes) = match entry.split_once('@') {
            Some((s, m)) => (s, Some(m)),
            None => (entry, None),
        };
        crate::strategy::check_name(strategy)?;
        let mut v = Variant {
            strategy,
            modes: Vec::new(),
        };
        for m in modes.into_iter().flat_map(|m| m.split('+')) {
            let (param, names) = if Execution::NAMES.contains(&m) {
                ("execution", Execution::NAMES)
            } else if Partition::NAMES.contains(&m) {
                ("partition", Partition::NAMES)
            } else if Coordination::NAMES.contains(&m) {
                ("coordination", Coordination::NAMES)
            } else {
                return Err(format!(
                    "strategy entry `{}`: unknown mode `{}` (modes: {} for search.execution, {} for search.partition, {} for search.coordination; e.g. voronoi-rate@async+geodesic)",
                    crate::scenario::input::quote(entry),
                    crate::scenario::input::quote(m),
                    Execution::NAMES.join(", "),
                    Partition::NAMES.join(", "),
                    Coordination::NAMES.join(", ")
                ));
            };
            if v.modes.iter().any(|(p, _)| *p == param) {
                return Err(format!(
                    "strategy entry `{}`: two values of search.{param}",
                    crate::scenario::input::quote(entry)
                ));
            }
            let name = names.iter().find(|n| **n == m).expect("listed");
            v.modes.push((param, name));
        }
        Ok(v)
    }

    /// Checks an entry ([`Variant::parse`]).
    pub fn check(entry: &str) -> std::result::Result<(), String> {
        Variant::parse(entry).map(|_| ())
    }

    /// True when the entry sets `param` (`execution`, `partition`).
    pub fn sets(&self, param: &str) -> bool {
        self.modes.iter().any(|(p, _)| *p == param)
    }

    /// The runs this entry stands for on `scenario`, in one spelling: the strategy with the
    /// execution and partition it runs with (`voronoi-mc` and `voronoi-mc@sync` on a
    /// synchronous scenario are both `voronoi-mc@sync+euclidean`).
    pub fn canonical(&self, scenario: &Scenario) -> Result<String> {
        let p = self.apply(scenario)?.params;
        Ok(format!(
            "{}@{}+{}",
            self.strategy,
            p.execution.name(),
            p.partition.name()
        ))
    }

    /// Checks a compare's entries on `scenario`: each parses, names a strategy of `registry`
    /// and sets valid modes, and no two stand for the same runs ([`Variant::canonical`]).
    pub fn check_entries(
        entries: &[String],
        registry: &crate::strategy::Registry,
        scenario: &Scenario,
    ) -> Result<()> {
        let mut runs_of: Vec<(String, &str)> = Vec::new();
        for name in entries {
            let v = Variant::parse(name).map_err(Error::Usage)?;
            registry
                .make(v.strategy)
                .map_err(|e| Error::Usage(e.to_string()))?;
            let same = v.canonical(scenario)?;
            if let Some((_, other)) = runs_of.iter().find(|(c, _)| *c == same) {
                return Err(Error::Usage(format!(
                    "--strategies: `{other}` and `{name}` are the same runs ({same} on this scenario); give one"
                )));
            }
            runs_of.push((same, name));
        }
        Ok(())
    }

    /// An error when a `--sweep` of `key` would not change the runs of one of `entries`
    /// (an entry that sets the swept parameter itself, `voronoi-rate@async` with
    /// `--sweep search.execution=...`).
    pub fn check_sweep(key: &str, entries: &[String]) -> Result<()> {
        let param = key.strip_prefix("search.").unwrap_or("");
        match entries
            .iter()
            .find(|s| Variant::parse(s).is_ok_and(|v| v.sets(param)))
        {
            Some(s) => Err(Error::Usage(format!(
                "--sweep {key}: the entry `{s}` of --strategies sets it itself, so the sweep would not change its runs"
            ))),
            None => Ok(()),
        }
    }

    /// `scenario` with this entry's modes set.
    pub fn apply(&self, scenario: &Scenario) -> Result<Scenario> {
        let mut sc = scenario.clone();
        for (param, value) in &self.modes {
            sc.set(param, Value::Text(value))
                .map_err(|e| Error::Usage(format!("`{}`: {}", e.field, e.message)))?;
        }
        Ok(sc)
    }
}
