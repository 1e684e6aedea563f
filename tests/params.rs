//! One path for every parameter: the scenario file, `Scenario::set` (what the CLI's flags and
//! Python's keywords call) and `Scenario::validate` give the same bound and the same message,
//! from the one table `podsearch::params::SEARCH_PARAMS`; names parse through `FromStr`;
//! obstacles added in code follow the file's rules.

use podsearch::backend::BackendChoice;
use podsearch::params::{Bounds, Execution, Partition, Value, SEARCH_PARAMS};
use podsearch::scenario::{gaussian_pod, Gaussian, SensingMode};
use podsearch::{grid::Grid, Error, Scenario, SearchParams};
use std::path::Path;

/// A valid scenario file with `[search]` key `key` set to `value` (replacing its line).
fn toml_with(key: &str, value: &str) -> String {
    let mut search = vec![
        ("beta", "0.2".to_string()),
        ("sensing_radius", "1.0".into()),
        ("u_max", "1.0".into()),
        ("samples", "50".into()),
        ("iterations", "3".into()),
        ("seed", "1".into()),
    ];
    match search.iter_mut().find(|(k, _)| *k == key) {
        Some(slot) => slot.1 = value.to_string(),
        None => search.push((key, value.to_string())),
    }
    let lines: Vec<String> = search.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    format!(
        "[grid]\nwidth = 12\nheight = 12\n[pod]\ngaussians = [{{ x = 5.0, y = 5.0, sigma = 2.0, weight = 1.0 }}]\n\
         [robots]\npositions = [[2.5, 2.5]]\n[search]\n{}\n",
        lines.join("\n")
    )
}

fn small() -> Scenario {
    let grid = Grid::new(12, 12);
    let g = Gaussian {
        x: 5.0,
        y: 5.0,
        sigma: 2.0,
        weight: 1.0,
    };
    let pod = gaussian_pod(&grid, &[g], 0.0);
    Scenario::new(grid, pod, vec![[2.5, 2.5]], SearchParams::default())
}

fn message(e: &Error) -> String {
    match e {
        Error::Invalid { field, message, .. } => format!("field `{field}`: {message}"),
        e => panic!("not an Invalid error: {e}"),
    }
}

/// The values just outside each parameter's bounds (and one of the wrong kind), as TOML text
/// and as a `Value`.
fn outside(bounds: Bounds) -> Vec<(String, Value<'static>)> {
    match bounds {
        Bounds::Int { lo, hi } => vec![
            (format!("{}", hi + 1), Value::Int(hi + 1)),
            (format!("{}", lo - 1), Value::Int(lo - 1)),
            ("2.5".into(), Value::Float(2.5)),
        ],
        Bounds::Seed => vec![("\"one\"".into(), Value::Text("one"))],
        Bounds::Float {
            lo,
            hi,
            lo_open,
            hi_open,
            ..
        } => {
            // above the bounds, or not a number where `inf` is allowed
            let mut v = vec![if hi.is_infinite() {
                ("nan".into(), Value::Float(f64::NAN))
            } else {
                (
                    format!("{:?}", hi * 2.0 + 1.0),
                    Value::Float(hi * 2.0 + 1.0),
                )
            }];
            if lo_open {
                v.push((format!("{lo:?}"), Value::Float(lo)));
            } else {
                v.push((format!("{:?}", lo - 1.0), Value::Float(lo - 1.0)));
            }
            if hi_open {
                v.push((format!("{hi:?}"), Value::Float(hi)));
            }
            v
        }
        Bounds::Choice(_) => vec![("\"sideways\"".into(), Value::Text("sideways"))],
    }
}

#[test]
fn the_file_and_set_refuse_the_same_values_with_the_same_message() {
    let file = Path::new("p.toml");
    let mut checked = 0;
    for p in SEARCH_PARAMS {
        for (text, value) in outside(p.bounds) {
            let from_file = Scenario::parse(&toml_with(p.name, &text), file);
            let mut sc = small();
            let from_set = sc.set(p.name, value).map_err(|e| e.in_file(file));
            let (Err(a), Err(b)) = (&from_file, &from_set) else {
                panic!(
                    "{} = {text}: file {:?}, set {:?}",
                    p.name,
                    from_file.is_ok(),
                    from_set.is_ok()
                );
            };
            // type errors differ in wording between TOML's reader and `set`; bounds do not
            let same_kind = matches!(
                (p.bounds, value),
                (Bounds::Int { .. }, Value::Int(_))
                    | (Bounds::Float { .. }, Value::Float(_))
                    | (Bounds::Choice(_), Value::Text(_))
            );
            if same_kind {
                assert_eq!(message(a), message(b), "{} = {text}", p.name);
            }
            assert!(
                message(b).starts_with(&format!("field `search.{}`", p.name)),
                "{}",
                message(b)
            );
            checked += 1;
        }
    }
    assert!(checked >= 2 * SEARCH_PARAMS.len());
}

#[test]
fn a_scenario_built_in_code_is_held_to_the_same_bounds() {
    // validate catches what a caller wrote into the fields directly, with set's message
    for p in SEARCH_PARAMS {
        let Bounds::Float { hi, .. } = p.bounds else {
            continue;
        };
        let mut sc = small();
        let bad = if hi.is_infinite() {
            f64::NAN
        } else {
            hi * 2.0 + 1.0
        };
        let e = sc.set(p.name, Value::Float(bad)).unwrap_err();
        let mut raw = small();
        match p.name {
            "beta" => raw.params.beta = bad,
            "sensing_radius" => raw.params.sensing_radius = bad,
            "u_max" => raw.params.u_max = bad,
            "dt" => raw.params.dt = bad,
            "goal_tolerance" => raw.params.goal_tolerance = bad,
            "comm_range" => raw.params.comm_range = bad,
            "comm_latency" => raw.params.comm_latency = bad,
            "comm_loss" => raw.params.comm_loss = bad,
            "comm_timeout" => raw.params.comm_timeout = bad,
            other => panic!("a float parameter this test does not know: {other}"),
        }
        let v = raw.validate().unwrap_err();
        assert_eq!(message(&v), e.to_string(), "{}", p.name);
    }
}

#[test]
fn a_new_seed_redraws_random_placements_and_per_robot_lists_go_to_the_team() {
    let text = toml_with("seed", "3").replace("positions = [[2.5, 2.5]]", "random = 3");
    let sc = Scenario::parse(&text, Path::new("r.toml")).unwrap();
    let mut other = sc.clone();
    other.set("seed", Value::UInt(u64::MAX)).unwrap();
    assert_eq!(other.params.seed, u64::MAX);
    // the file's own rule: random = 3 from seed u64::MAX
    let expected = podsearch::scenario::random_positions(&sc.grid, 3, u64::MAX).unwrap();
    assert_eq!(other.robots, expected);
    assert_ne!(other.robots, sc.robots);
    other
        .set("u_max", Value::PerRobot(&[1.0, 0.5, 2.0]))
        .unwrap();
    assert_eq!(other.team.u_max, Some(vec![1.0, 0.5, 2.0]));
    other.validate().unwrap();
    let e = other.set("beta", Value::PerRobot(&[0.5, 1.5])).unwrap_err();
    assert_eq!(e.field, "robots.beta[1]");
    let e = other.set("samples", Value::PerRobot(&[1.0])).unwrap_err();
    assert_eq!(e.field, "search.samples");
}

#[test]
fn names_parse_from_the_one_list_and_unknown_ones_get_the_nearest() {
    for (i, n) in SensingMode::NAMES.iter().enumerate() {
        let m: SensingMode = n.parse().unwrap();
        assert_eq!(m, SensingMode::ALL[i]);
        assert_eq!(m.name(), *n);
    }
    for (i, n) in BackendChoice::NAMES.iter().enumerate() {
        let b: BackendChoice = n.parse().unwrap();
        assert_eq!(b, BackendChoice::ALL[i]);
        assert_eq!(b.name(), *n);
    }
    let e = "at-goal".parse::<SensingMode>().unwrap_err().to_string();
    assert!(
        e.contains("did you mean `at_goal`") && e.contains("swept"),
        "{e}"
    );
    let e = "cuda".parse::<BackendChoice>().unwrap_err().to_string();
    assert_eq!(e, "unknown backend `cuda` (one of: auto, cpu, gpu)");
    for (i, n) in Execution::NAMES.iter().enumerate() {
        assert_eq!(n.parse::<Execution>().unwrap(), Execution::ALL[i]);
        assert_eq!(Execution::ALL[i].name(), *n);
    }
    for (i, n) in Partition::NAMES.iter().enumerate() {
        assert_eq!(n.parse::<Partition>().unwrap(), Partition::ALL[i]);
        assert_eq!(Partition::ALL[i].name(), *n);
    }
    // an unknown execution or partition in a scenario is one line naming the field and the
    // valid values
    let mut sc = podsearch::Scenario::new(
        podsearch::grid::Grid::new(4, 4),
        vec![1.0; 16],
        vec![[0.5, 0.5]],
        podsearch::SearchParams::default(),
    );
    for (name, bad, valid) in [
        ("execution", "asynch", "\"sync\" or \"async\""),
        ("partition", "voronoi", "\"euclidean\" or \"geodesic\""),
    ] {
        let e = sc.set(name, Value::Text(bad)).unwrap_err().to_string();
        assert_eq!(
            e,
            format!("field `search.{name}`: `{bad}`: expected {valid}"),
            "{name}"
        );
        assert!(!e.contains('\n'));
    }
}

/// The cells whose centres lie strictly inside the triangle `t`, by sign tests.
fn inside_triangle(t: [[f64; 2]; 3], w: usize, h: usize) -> Vec<bool> {
    let side = |a: [f64; 2], b: [f64; 2], p: [f64; 2]| {
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
    };
    let mut v = vec![false; w * h];
    for r in 0..h {
        for c in 0..w {
            let p = [c as f64 + 0.5, r as f64 + 0.5];
            let s = [
                side(t[0], t[1], p),
                side(t[1], t[2], p),
                side(t[2], t[0], p),
            ];
            v[r * w + c] = s.iter().all(|&x| x > 0.0) || s.iter().all(|&x| x < 0.0);
        }
    }
    v
}

#[test]
fn add_obstacle_blocks_the_cells_inside_and_refuses_what_a_file_would() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for _ in 0..50 {
        let mut sc = small();
        // vertices off the half-integers, so no centre lies on an edge
        let mut pt = || {
            [
                rng.random_range(0.0..12.0f64),
                rng.random_range(0.0..12.0f64),
            ]
        };
        let t = [pt(), pt(), pt()];
        if (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0])
            == 0.0
        {
            continue;
        }
        sc.add_obstacle(&t).unwrap();
        assert_eq!(sc.grid.blocked, inside_triangle(t, 12, 12), "{t:?}");
        for (i, &b) in sc.grid.blocked.iter().enumerate() {
            assert!(!b || sc.pod[i] == 0.0);
        }
    }
    let mut sc = small();
    let bow_tie = [[1.0, 1.0], [8.0, 5.0], [8.0, 1.0], [1.0, 3.0]];
    let e = sc.add_obstacle(&bow_tie).unwrap_err().to_string();
    assert!(
        e.contains("obstacle.points") && e.contains("meets edge"),
        "{e}"
    );
    let e = sc
        .add_obstacle(&[[1.0, 1.0], [f64::NAN, 2.0], [3.0, 1.0]])
        .unwrap_err();
    assert!(e.to_string().contains("obstacle.points[1]"), "{e}");
    assert!(
        sc.grid.blocked.iter().all(|&b| !b),
        "a refused polygon blocks nothing"
    );
}
