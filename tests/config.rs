//! The run configuration: defaults, partial files, overrides, round trips, and
//! an error naming the file and the key for every kind of bad input.

use spheroid::biology::proliferation::ProliferationParams;
use spheroid::energy::EnergyParams;
use spheroid::io::config::{
    Config, ConfigError, InitialMesh, IntegratorConfig, IntegratorKind, MechanicsConfig, Profile,
    DEFAULT_TOML,
};
use std::path::{Path, PathBuf};

fn default_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/default.toml")
}

/// Write `text` to `config.toml` in a fresh temporary folder.
fn file_with(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("config.toml");
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

/// Load `text` from a file and return the error message, which must name the
/// file and `key` and be one line.
fn file_error(text: &str, key: &str) -> String {
    let (_dir, p) = file_with(text);
    let e = Config::load(Some(&p), &[]).expect_err(text);
    let msg = e.to_string();
    assert!(
        msg.contains(&p.display().to_string()),
        "no file name in: {msg}"
    );
    assert!(
        msg.contains(&format!("'{key}'")),
        "no key '{key}' in: {msg}"
    );
    assert!(!msg.contains('\n'), "not one line: {msg}");
    msg
}

/// Apply one override to the default and return the error message, which must
/// name `--set` and `key`.
fn set_error(arg: &str, key: &str) -> String {
    let e = Config::load(None, &[arg.to_string()]).expect_err(arg);
    let msg = e.to_string();
    assert!(msg.starts_with("--set: "), "no --set in: {msg}");
    assert!(msg.contains(key), "no key {key} in: {msg}");
    assert!(!msg.contains('\n'), "not one line: {msg}");
    msg
}

#[test]
fn default_file_equals_compiled_in_default_and_the_published_values() {
    let from_file = Config::load(Some(&default_path()), &[]).unwrap();
    let c = Config::default();
    assert_eq!(from_file, c);
    assert_eq!(Config::load(None, &[]).unwrap(), c);
    assert_eq!(
        std::fs::read_to_string(default_path()).unwrap(),
        DEFAULT_TOML
    );
    // The published defaults (docs/configuration.md).
    assert_eq!(c.seed, 1);
    assert_eq!(c.mesh.initial, InitialMesh::Generate);
    assert_eq!(c.mesh.cells, 50);
    assert!(c.mesh.relax);
    assert_eq!(c.mesh.relax_max_force, 0.5);
    assert_eq!(
        c.mesh.relax_max_force,
        spheroid::relax::RelaxOptions::default().max_force
    );
    assert_eq!(
        c.mesh.renumber_every,
        spheroid::io::config::DEFAULT_RENUMBER_EVERY
    );
    assert_eq!(c.mesh.renumber_every, 10_000);
    assert_eq!(c.mechanics.kappa_v, 100.0);
    assert_eq!(c.mechanics.gamma_surface, 1.0);
    assert_eq!(c.mechanics.gamma_lni, 9.0);
    assert_eq!(c.mechanics.gamma_bulk, 1.0);
    assert_eq!(c.proliferation.lambda, 1);
    assert_eq!(c.proliferation.k0, 0.01);
    assert_eq!(c.proliferation.growth_rate, 1.0);
    assert_eq!(c.proliferation.profile, Profile::Exponential);
    assert_eq!(c.proliferation.division_volume, 2.0);
    assert_eq!(c.activity.sigma, 0.0);
    assert_eq!(c.activity.tau_m, 1.0);
    assert_eq!(c.activity.gamma0, 1.0);
    assert_eq!(c.rearrangement.l_th, 0.01);
    assert_eq!(c.rearrangement.l_new, 0.001);
    assert_eq!(c.rearrangement.min_age, 0.02);
    assert_eq!(c.division.max_tries, 20);
    assert_eq!(c.integrator.kind, IntegratorKind::Explicit);
    assert_eq!(c.integrator.dt, 1e-3);
    assert_eq!(
        c.integrator.s_solver,
        spheroid::integrate::semi_implicit::SSolver::Cg
    );
    assert_eq!(c.integrator.error_tol, 1e-3);
    assert_eq!(c.integrator.dt_min, 1e-7);
    assert_eq!(c.integrator.dt_max, 4e-3);
    assert_eq!(
        c.integrator.error_norm,
        spheroid::integrate::semi_implicit::ErrorNorm::Rms
    );
    assert!(!c.integrator.allow_needle_flips);
    assert_eq!(c.run.target_cells, 2000);
    assert_eq!(c.run.t_max, None);
    assert_eq!(c.run.output_every, 10.0);
    assert_eq!(c.run.checkpoint_every, 10.0);
    assert_eq!(c.run.validate_every, 0.0);
    assert!(!c.run.movie);
    assert_eq!(c.analysis.section_normal, [0.0, 0.0, 1.0]);
    assert_eq!(c.division.plane, spheroid::rewrite::PlaneRule::Cube);
    assert_eq!(Config::keys().len(), 38);
}

#[test]
fn parameter_structs_of_other_modules_follow_the_config() {
    // The modules' own defaults agree with the published default file.
    let c = Config::default();
    assert_eq!(c.energy_params(), EnergyParams::default());
    assert_eq!(c.proliferation_params(), ProliferationParams::default());
    let c = Config::load(
        None,
        &[
            "mechanics.gamma_surface=2".into(),
            "proliferation.lambda=3".into(),
            "proliferation.profile=uniform".into(),
        ],
    )
    .unwrap();
    let e = c.energy_params();
    assert_eq!(e.gamma_surface, 2.0);
    let p = c.proliferation_params();
    assert_eq!((p.lambda, p.profile), (3, Profile::Uniform));
}

#[test]
fn every_default_key_has_a_comment() {
    let lines: Vec<&str> = DEFAULT_TOML.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') || t.starts_with('[') {
            continue;
        }
        let commented = t.contains('#') || (i > 0 && lines[i - 1].trim().starts_with('#'));
        assert!(commented, "default.toml line {}: no comment: {t}", i + 1);
    }
}

#[test]
fn a_partial_file_fills_in_defaults() {
    let (_dir, p) =
        file_with("seed = 7\n[mechanics]\ngamma_lni = 3\n[integrator]\nkind = \"implicit\"\n");
    let c = Config::load(Some(&p), &[]).unwrap();
    let d = Config::default();
    let expected = Config {
        seed: 7,
        // The integer 3 is taken as a float.
        mechanics: MechanicsConfig {
            gamma_lni: 3.0,
            ..d.mechanics.clone()
        },
        integrator: IntegratorConfig {
            kind: IntegratorKind::Implicit,
            ..d.integrator.clone()
        },
        ..d.clone()
    };
    assert_eq!(c, expected);
    // An empty file is the default.
    assert_eq!(
        Config::from_toml_str("", "empty.toml").unwrap(),
        Config::default()
    );
}

#[test]
fn overrides_apply_in_order_over_the_file() {
    let (_dir, p) = file_with("seed = 7\n[mechanics]\ngamma_lni = 3.0\n");
    let sets: Vec<String> = [
        "mechanics.gamma_lni=9",
        "seed=3",
        "proliferation.profile=uniform",
        "analysis.section_normal=[1,0,0]",
        "integrator.kind=\"implicit\"",
        "run.target_cells = 500",
        "seed=4",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let c = Config::load(Some(&p), &sets).unwrap();
    assert_eq!(c.mechanics.gamma_lni, 9.0);
    assert_eq!(c.seed, 4);
    assert_eq!(c.proliferation.profile, Profile::Uniform);
    assert_eq!(c.analysis.section_normal, [1.0, 0.0, 0.0]);
    assert_eq!(c.integrator.kind, IntegratorKind::Implicit);
    assert_eq!(c.run.target_cells, 500);
    assert_eq!(c.mechanics.kappa_v, 100.0);
    // A whole section as an inline table merges key by key.
    let c = Config::load(None, &["mechanics={gamma_surface=2}".into()]).unwrap();
    assert_eq!(c.mechanics.gamma_surface, 2.0);
    assert_eq!(c.mechanics.gamma_lni, 9.0);
    // with_overrides and with_value do the same on a Config.
    let d = Config::default()
        .with_overrides(&["mechanics.gamma_surface=2".into()])
        .unwrap();
    assert_eq!(d, c);
    let e = Config::default()
        .with_value(
            "mechanics.gamma_surface",
            toml::Value::Float(2.0),
            "sweep.toml",
        )
        .unwrap();
    assert_eq!(e, c);
    assert_eq!(
        e.value("mechanics.gamma_surface"),
        Some(toml::Value::Float(2.0))
    );
    assert_eq!(e.value("mechanics.nope"), None);
}

#[test]
fn resolved_config_round_trips() {
    let sets: Vec<String> = [
        "seed=12345678901",
        "mesh.initial=\"/data/some mesh.vt3d\"",
        "mesh.cells=500",
        "mechanics.gamma_lni=0.1111111111111111",
        "proliferation.lambda=4",
        "proliferation.profile=uniform",
        "activity.sigma=0.35",
        "integrator.kind=implicit",
        "integrator.dt=0.0123456789",
        "run.t_max=1e300",
        "run.validate_every=2.5",
        "analysis.section_normal=[0.3, -1e-7, 2]",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for c in [Config::default(), Config::load(None, &sets).unwrap()] {
        let text = c.to_toml_string();
        let back = Config::from_toml_str(&text, "resolved.toml").unwrap();
        assert_eq!(back, c, "{text}");
        // Every key is written out.
        let table: toml::Table = text.parse().unwrap();
        for key in Config::keys() {
            let mut cur = table.get(key.split('.').next().unwrap());
            for seg in key.split('.').skip(1) {
                cur = cur.and_then(|v| v.get(seg));
            }
            assert!(cur.is_some(), "resolved config lacks {key}");
        }
        // And a file written from it loads the same through `load`.
        let (_dir, p) = file_with(&text);
        assert_eq!(Config::load(Some(&p), &[]).unwrap(), c);
    }
}

#[test]
fn relative_mesh_paths_are_relative_to_the_config_file() {
    let (dir, p) = file_with("[mesh]\ninitial = \"meshes/a.vt3d\"\n");
    let c = Config::load(Some(&p), &[]).unwrap();
    let InitialMesh::File(f) = &c.mesh.initial else {
        panic!("expected a file, got {:?}", c.mesh.initial)
    };
    assert!(f.is_absolute());
    assert_eq!(
        f,
        &std::path::absolute(dir.path().join("meshes/a.vt3d")).unwrap()
    );
    // The resolved file, read from elsewhere, still points at the same mesh.
    let (_other, q) = file_with(&c.to_toml_string());
    assert_eq!(Config::load(Some(&q), &[]).unwrap(), c);
    // from_toml_str keeps paths as written.
    let c = Config::from_toml_str("[mesh]\ninitial = \"a.vt3d\"\n", "x.toml").unwrap();
    assert_eq!(c.mesh.initial, InitialMesh::File("a.vt3d".into()));
}

#[test]
fn unknown_keys_are_named_at_every_level() {
    let m = file_error("sed = 3\n", "sed");
    assert!(m.contains("unknown key"), "{m}");
    let m = file_error("[mechanics]\ngama_lni = 9.0\n", "mechanics.gama_lni");
    assert!(m.contains("unknown key"), "{m}");
    assert!(m.contains("did you mean 'mechanics.gamma_lni'"), "{m}");
    file_error("[mechanic]\ngamma_lni = 9.0\n", "mechanic");
    file_error("[mechanics.extra]\nx = 1\n", "mechanics.extra");
    file_error("[run]\nt_max = 10.0\n[run.sub]\ndeep = 1\n", "run.sub");
    file_error("[[mesh]]\ncells = 5\n", "mesh");
}

#[test]
fn wrong_types_are_named() {
    let m = file_error("[integrator]\ndt = \"fast\"\n", "integrator.dt");
    assert!(m.contains("expected a number"), "{m}");
    assert!(m.contains("\"fast\""), "{m}");
    file_error("seed = 1.5\n", "seed");
    file_error("mesh = 3\n", "mesh");
    file_error("[mesh]\ninitial = 3\n", "mesh.initial");
    file_error("[mechanics]\nkappa_v = [1.0]\n", "mechanics.kappa_v");
    file_error(
        "[analysis]\nsection_normal = [1.0, 0.0]\n",
        "analysis.section_normal",
    );
    file_error(
        "[analysis]\nsection_normal = [1.0, \"a\", 0.0]\n",
        "analysis.section_normal",
    );
    file_error(
        "[analysis]\nsection_normal = 1.0\n",
        "analysis.section_normal",
    );
    let m = file_error(
        "[proliferation]\nprofile = \"linear\"\n",
        "proliferation.profile",
    );
    assert!(m.contains("linear"), "{m}");
    file_error("[integrator]\nkind = \"rk4\"\n", "integrator.kind");
    // Too large for the field's integer type.
    let m = file_error(
        "[proliferation]\nlambda = 5000000000\n",
        "proliferation.lambda",
    );
    assert!(m.contains("5000000000"), "{m}");
}

#[test]
fn every_range_rule_is_enforced_with_file_and_key() {
    let cases = [
        (
            "[integrator]\ndt = -1.0",
            "integrator.dt",
            "must be > 0, got -1",
        ),
        ("[integrator]\ndt = 0.0", "integrator.dt", "must be > 0"),
        ("[integrator]\ndt = inf", "integrator.dt", "finite"),
        ("[integrator]\ndt = nan", "integrator.dt", "finite"),
        ("[mechanics]\nkappa_v = -0.5", "mechanics.kappa_v", ">= 0"),
        (
            "[mechanics]\ngamma_surface = -1",
            "mechanics.gamma_surface",
            ">= 0",
        ),
        ("[mechanics]\ngamma_lni = -1", "mechanics.gamma_lni", ">= 0"),
        (
            "[mechanics]\ngamma_bulk = -1",
            "mechanics.gamma_bulk",
            ">= 0",
        ),
        (
            "[mechanics]\ngamma_bulk = -inf",
            "mechanics.gamma_bulk",
            "finite",
        ),
        ("[activity]\ngamma0 = -1", "activity.gamma0", ">= 0"),
        ("[activity]\nsigma = -0.1", "activity.sigma", ">= 0"),
        ("[activity]\ntau_m = 0", "activity.tau_m", "> 0"),
        (
            "[proliferation]\nlambda = 0",
            "proliferation.lambda",
            ">= 1",
        ),
        (
            "[proliferation]\nlambda = -2",
            "proliferation.lambda",
            "non-negative",
        ),
        ("[proliferation]\nk0 = -0.01", "proliferation.k0", ">= 0"),
        (
            "[proliferation]\ngrowth_rate = -1",
            "proliferation.growth_rate",
            ">= 0",
        ),
        (
            "[proliferation]\ndivision_volume = 1.0",
            "proliferation.division_volume",
            "> 1",
        ),
        ("[rearrangement]\nl_th = 0", "rearrangement.l_th", "> 0"),
        ("[rearrangement]\nl_new = 0", "rearrangement.l_new", "> 0"),
        (
            "[rearrangement]\nl_new = 0.02",
            "rearrangement.l_new",
            "< rearrangement.l_th",
        ),
        (
            "[rearrangement]\nl_th = 0.001",
            "rearrangement.l_new",
            "< rearrangement.l_th",
        ),
        (
            "[rearrangement]\nmin_age = -1",
            "rearrangement.min_age",
            ">= 0",
        ),
        ("[division]\nmax_tries = 0", "division.max_tries", ">= 1"),
        ("[run]\ntarget_cells = 0", "run.target_cells", ">= 1"),
        ("[run]\nt_max = 0", "run.t_max", "> 0"),
        ("[run]\noutput_every = 0", "run.output_every", "> 0"),
        (
            "[run]\ncheckpoint_every = -10",
            "run.checkpoint_every",
            "> 0",
        ),
        ("[run]\nvalidate_every = -1", "run.validate_every", ">= 0"),
        ("[mesh]\ncells = 0", "mesh.cells", ">= 1"),
        ("[mesh]\ninitial = \"\"", "mesh.initial", "empty"),
        ("seed = -1", "seed", "non-negative"),
        (
            "[analysis]\nsection_normal = [0, 0, 0]",
            "analysis.section_normal",
            "nonzero",
        ),
        (
            "[analysis]\nsection_normal = [0, nan, 1]",
            "analysis.section_normal",
            "finite",
        ),
    ];
    for (text, key, what) in cases {
        let m = file_error(text, key);
        assert!(m.contains(what), "{text:?}: {m}");
    }
    // The exact shape of a range message.
    let (_dir, p) = file_with("[integrator]\ndt = -1\n");
    assert_eq!(
        Config::load(Some(&p), &[]).unwrap_err().to_string(),
        format!("{}: key 'integrator.dt': must be > 0, got -1", p.display())
    );
    // Boundary values that are allowed.
    for ok in [
        "[mechanics]\nkappa_v = 0\ngamma_lni = 0",
        "[proliferation]\nk0 = 0\ngrowth_rate = 0\ndivision_volume = 1.0000001",
        "[rearrangement]\nmin_age = 0",
        "[run]\nvalidate_every = 0\ntarget_cells = 1",
        "[analysis]\nsection_normal = [0, -3, 0]",
    ] {
        Config::from_toml_str(ok, "ok.toml").unwrap_or_else(|e| panic!("{ok:?}: {e}"));
    }
}

#[test]
fn syntax_errors_name_the_file_and_the_line() {
    let (_dir, p) = file_with("seed = 1\n[mechanics]\ngamma_lni = = 9\n");
    let e = Config::load(Some(&p), &[]).unwrap_err();
    let m = e.to_string();
    assert!(
        m.starts_with(&format!("{}: line 3: TOML syntax error: ", p.display())),
        "{m}"
    );
    assert!(!m.contains('\n'), "{m}");
    // A duplicate key is a syntax error too.
    let e = Config::from_toml_str("seed = 1\nseed = 2\n", "dup.toml").unwrap_err();
    assert!(matches!(e, ConfigError::Syntax { .. }), "{e}");
    assert!(e.to_string().starts_with("dup.toml: line 2: "), "{e}");
}

#[test]
fn a_missing_file_is_named() {
    let e = Config::load(Some(Path::new("/nonexistent/cfg.toml")), &[]).unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/cfg.toml: "), "{e}");
}

#[test]
fn bad_set_arguments_are_named() {
    // Unknown keys, at either level.
    let m = set_error("mechanics.gama_lni=9", "'mechanics.gama_lni'");
    assert!(m.contains("unknown key"), "{m}");
    set_error("nope=1", "'nope'");
    set_error("mechanics..gamma_lni=1", "'mechanics..gamma_lni'");
    set_error("seed.x=1", "'seed.x'");
    set_error("mechanics={gama_lni=1}", "'mechanics.gama_lni'");
    // Not KEY=VALUE.
    let m = set_error("mechanics.gamma_lni", "'mechanics.gamma_lni'");
    assert!(m.contains("KEY=VALUE"), "{m}");
    set_error("=4", "'=4'");
    // Bad values: wrong type, out of range, unknown variant.
    let m = set_error("integrator.dt=fast", "'integrator.dt'");
    assert!(m.contains("expected a number"), "{m}");
    set_error("integrator.dt=-1", "'integrator.dt'");
    set_error("proliferation.profile=linear", "'proliferation.profile'");
    set_error("analysis.section_normal=[1,0", "'analysis.section_normal'");
    set_error("mechanics=3", "'mechanics'");
    // A value from --set is blamed on --set even when a file was loaded too.
    let (_dir, p) = file_with("seed = 2\n");
    let e = Config::load(Some(&p), &["run.t_max=-5".into()]).unwrap_err();
    assert_eq!(e.to_string(), "--set: key 'run.t_max': must be > 0, got -5");
    // And a value from the file is blamed on the file even after overrides.
    let (_dir, p) = file_with("[run]\nt_max = -5.0\n");
    let e = Config::load(Some(&p), &["seed=9".into()]).unwrap_err();
    assert!(e.to_string().starts_with(&p.display().to_string()), "{e}");
    // with_value names the caller's source.
    let e = Config::default()
        .with_value(
            "mechanics.gamma_lni",
            toml::Value::Float(-1.0),
            "sweep.toml",
        )
        .unwrap_err();
    assert_eq!(e.key(), Some("mechanics.gamma_lni"));
    assert!(e.to_string().starts_with("sweep.toml: "), "{e}");
}
