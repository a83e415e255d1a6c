//! `cargo xtask new-environment <Name>`: writes a working 1-DOF pendulum environment under a
//! new name, ready to be edited into the user's own plant (docs/new-environment.md).
//!
//! Everything is checked before anything is written: the name, and that none of the files,
//! crates, FMU names or exports it would create exists already. The templates are the files of
//! `xtask/templates/`, with `{{Name}}`, `{{snake}}` and `{{kebab}}` replaced.

use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The environment definition (`environments/src/<snake>.rs`).
const ENVIRONMENT: &str = include_str!("../templates/environment.rs");
/// `fmus/<kebab>-plant/Cargo.toml`.
const PLANT_MANIFEST: &str = include_str!("../templates/plant-Cargo.toml");
/// `fmus/<kebab>-plant/src/lib.rs`.
const PLANT_LIB: &str = include_str!("../templates/plant-lib.rs");
/// `fmus/<kebab>-controller/Cargo.toml`.
const CONTROLLER_MANIFEST: &str = include_str!("../templates/controller-Cargo.toml");
/// `fmus/<kebab>-controller/src/lib.rs`.
const CONTROLLER_LIB: &str = include_str!("../templates/controller-lib.rs");
/// `systems/<snake>.ssd`.
const SYSTEM: &str = include_str!("../templates/system.ssd");

/// The spellings of an environment's name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Names {
    /// The type name, `UpperCamelCase` (`DoublePendulum`).
    pub name: String,
    /// The module and file name (`double_pendulum`).
    pub snake: String,
    /// The crate-name stem (`double-pendulum`).
    pub kebab: String,
}

impl Names {
    /// Validates `name` as an `UpperCamelCase` Rust identifier (ASCII letters and digits, an
    /// upper-case first letter, at least one lower-case letter, no underscores) and derives
    /// the other spellings.
    pub fn new(name: &str) -> Result<Self, String> {
        let rule = "an environment name is an UpperCamelCase Rust identifier: ASCII letters and \
                    digits, starting with an upper-case letter (e.g. Pendulum, CartPole, Arm3)";
        if name.is_empty() {
            return Err(format!("empty name: {rule}"));
        }
        if let Some(bad) = name.chars().find(|c| !c.is_ascii_alphanumeric()) {
            return Err(format!("{name:?} contains {bad:?}: {rule}"));
        }
        if !name.starts_with(|c: char| c.is_ascii_uppercase()) {
            return Err(format!(
                "{name:?} does not start with an upper-case letter: {rule}"
            ));
        }
        if !name.chars().any(|c| c.is_ascii_lowercase()) {
            return Err(format!("{name:?} has no lower-case letter: {rule}"));
        }
        if name == "Self" {
            return Err(format!("{name:?} is a Rust keyword: {rule}"));
        }
        let snake = snake_case(name);
        Ok(Self {
            name: name.to_string(),
            kebab: snake.replace('_', "-"),
            snake,
        })
    }

    /// `template` with the placeholders replaced.
    pub fn render(&self, template: &str) -> String {
        template
            .replace("{{Name}}", &self.name)
            .replace("{{snake}}", &self.snake)
            .replace("{{kebab}}", &self.kebab)
    }
}

/// `DoublePendulum` → `double_pendulum`, `HVACUnit` → `hvac_unit`, `Arm2` → `arm2`: a word
/// starts at an upper-case letter after a lower-case letter or digit, or at the last capital
/// of a run followed by a lower-case letter.
fn snake_case(name: &str) -> String {
    let chars: Vec<char> = name.chars().collect();
    let mut out = String::new();
    for (i, &c) in chars.iter().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            let prev = chars[i - 1];
            let next_lower = chars.get(i + 1).is_some_and(char::is_ascii_lowercase);
            if !prev.is_ascii_uppercase() || next_lower {
                out.push('_');
            }
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// One file the scaffold writes: its path relative to the workspace root and its contents.
#[derive(Debug)]
pub struct Planned {
    /// Path relative to the workspace root.
    pub path: PathBuf,
    /// Full contents (for `environments/src/lib.rs`: the edited file).
    pub contents: String,
    /// Whether the file exists and is being edited (only `lib.rs`).
    pub edit: bool,
}

/// Everything `new-environment` would write for `names` in the workspace at `root`, after
/// checking that none of it clashes with what is there; the error says what clashes.
pub fn plan(root: &Path, names: &Names) -> Result<Vec<Planned>, String> {
    let Names { name, snake, kebab } = names;
    let lib_path = Path::new("environments/src/lib.rs");
    let lib = std::fs::read_to_string(root.join(lib_path))
        .map_err(|e| format!("cannot read {}: {e}", lib_path.display()))?;
    if exports(&lib).iter().any(|e| e == name || e == snake) {
        return Err(format!(
            "environments already declares `{name}` or `{snake}` (environments/src/lib.rs): \
             an existing environment or module; pick another name"
        ));
    }
    let plant_crate = format!("{kebab}-plant");
    let controller_crate = format!("{kebab}-controller");
    let files = [
        (format!("environments/src/{snake}.rs"), ENVIRONMENT),
        (format!("fmus/{plant_crate}/Cargo.toml"), PLANT_MANIFEST),
        (format!("fmus/{plant_crate}/src/lib.rs"), PLANT_LIB),
        (
            format!("fmus/{controller_crate}/Cargo.toml"),
            CONTROLLER_MANIFEST,
        ),
        (
            format!("fmus/{controller_crate}/src/lib.rs"),
            CONTROLLER_LIB,
        ),
        (format!("systems/{snake}.ssd"), SYSTEM),
    ];
    for clash in [
        format!("environments/src/{snake}"),
        format!("fmus/{plant_crate}"),
        format!("fmus/{controller_crate}"),
        plant_crate.clone(),
        controller_crate.clone(),
    ]
    .iter()
    .chain(files.iter().map(|(p, _)| p))
    {
        if root.join(clash).exists() {
            return Err(format!(
                "{clash} already exists: `{name}` would overwrite it; pick another name"
            ));
        }
    }
    let identifiers = [format!("{name}Plant"), format!("{name}LearningController")];
    for (manifest, text) in workspace_manifests(root) {
        for wanted in [&plant_crate, &controller_crate] {
            if text.contains(&format!("name = \"{wanted}\"")) {
                return Err(format!(
                    "{} already names a crate `{wanted}`; pick another name",
                    manifest.display()
                ));
            }
        }
        for id in &identifiers {
            if text.contains(&format!("model-identifier = \"{id}\"")) {
                return Err(format!(
                    "{} already builds the FMU `{id}`; pick another name",
                    manifest.display()
                ));
            }
        }
    }
    let mut planned: Vec<Planned> = files
        .into_iter()
        .map(|(path, template)| Planned {
            path: path.into(),
            contents: names.render(template),
            edit: false,
        })
        .collect();
    planned.push(Planned {
        path: lib_path.into(),
        contents: add_to_lib(&lib, names),
        edit: true,
    });
    Ok(planned)
}

/// The identifiers `lib.rs` declares or re-exports: `pub mod x;` and the last segments of
/// `pub use` paths (`pub use a::{B, c};` gives `B`, `c`).
fn exports(lib: &str) -> Vec<String> {
    let mut names = Vec::new();
    for line in lib.lines().map(str::trim) {
        if let Some(module) = line.strip_prefix("pub mod ") {
            names.push(module.trim_end_matches(';').trim().to_string());
        } else if let Some(path) = line.strip_prefix("pub use ") {
            let items = path.trim_end_matches(';');
            let items = match items.split_once('{') {
                Some((_, inner)) => inner.trim_end_matches('}').to_string(),
                None => items.rsplit("::").next().unwrap_or_default().to_string(),
            };
            names.extend(items.split(',').map(|s| s.trim().to_string()));
        }
    }
    names
}

/// `lib.rs` with `pub mod <snake>;` and `pub use <snake>::<Name>;` inserted in alphabetical
/// place among their kind, and the new module added to the list in the crate docs.
fn add_to_lib(lib: &str, names: &Names) -> String {
    let Names { name, snake, .. } = names;
    let mut lines: Vec<String> = lib.lines().map(str::to_string).collect();
    // The module list in the docs: appended, the previous last item's `.` becoming `;`.
    if let Some(last) = lines.iter().rposition(|l| l.starts_with("//! - [`")) {
        if let Some(stem) = lines[last].strip_suffix('.') {
            lines[last] = format!("{stem};");
        }
        let doc = format!(
            "//! - [`{snake}`]: a damped pendulum, from `cargo xtask new-environment {name}`."
        );
        lines.insert(last + 1, doc);
    }
    insert_sorted(
        &mut lines,
        |l| l.starts_with("pub mod "),
        format!("pub mod {snake};"),
    );
    // Only the one-item re-exports of environments (`pub use arm2::Arm2;`), not the brace lists.
    insert_sorted(
        &mut lines,
        |l| l.starts_with("pub use ") && !l.contains('{'),
        format!("pub use {snake}::{name};"),
    );
    let mut out = String::new();
    for l in &lines {
        let _ = writeln!(out, "{l}");
    }
    out
}

/// Inserts `new` before the first line of the last run of lines matching `kind` that sorts
/// after it (or after that run's end), so a sorted run stays sorted; appends if no line
/// matches.
fn insert_sorted(lines: &mut Vec<String>, kind: impl Fn(&str) -> bool, new: String) {
    let Some(last) = lines.iter().rposition(|l| kind(l)) else {
        lines.push(new);
        return;
    };
    let mut first = last;
    while first > 0 && kind(&lines[first - 1]) {
        first -= 1;
    }
    let at = (first..=last)
        .find(|&i| lines[i].as_str() > new.as_str())
        .unwrap_or(last + 1);
    lines.insert(at, new);
}

/// The `Cargo.toml` of every crate directory at the root and in `fmus/`, with their text.
fn workspace_manifests(root: &Path) -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    for dir in [root.to_path_buf(), root.join("fmus")] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let manifest = entry.path().join("Cargo.toml");
            if let Ok(text) = std::fs::read_to_string(&manifest) {
                let shown = manifest
                    .strip_prefix(root)
                    .unwrap_or(&manifest)
                    .to_path_buf();
                out.push((shown, text));
            }
        }
    }
    out
}

/// Runs `cargo xtask new-environment <name>` in the workspace at `root`: validates, plans,
/// writes, and prints what it wrote and what to run next.
pub fn new_environment(root: &Path, name: &str) -> Result<()> {
    let planned = match Names::new(name).and_then(|names| Ok((plan(root, &names)?, names))) {
        Ok(p) => p,
        Err(why) => bail!("nothing written: {why}"),
    };
    let (planned, names) = planned;
    for file in &planned {
        let path = root.join(&file.path);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        std::fs::write(&path, &file.contents)
            .with_context(|| format!("cannot write {}", path.display()))?;
        let verb = if file.edit { "edited " } else { "wrote  " };
        println!("{verb} {}", file.path.display());
    }
    // The template is formatted for an 8-letter name; other lengths may need rewrapping.
    let sources: Vec<PathBuf> = planned
        .iter()
        .filter(|f| !f.edit && f.path.extension().is_some_and(|e| e == "rs"))
        .map(|f| root.join(&f.path))
        .collect();
    let formatted = std::process::Command::new("rustfmt")
        .args(["--edition", "2024"])
        .args(&sources)
        .status();
    if !formatted.is_ok_and(|s| s.success()) {
        eprintln!("note: rustfmt did not run on the new files; `cargo fmt` will tidy them");
    }
    let Names { name, snake, .. } = &names;
    println!(
        "\n`{name}` is a working damped pendulum: edit environments/src/{snake}.rs into your \
         plant (docs/new-environment.md), keeping systems/{snake}.ssd in step. Next:\n\
         \n  cargo test -p environments\
         \n  cargo xtask fmu\
         \n  cargo run --release -p orchestrator -- compare systems/{snake}.ssd --out results/{snake}"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_spelled_three_ways() {
        let n = Names::new("DoublePendulum").unwrap();
        assert_eq!(
            (n.snake.as_str(), n.kebab.as_str()),
            ("double_pendulum", "double-pendulum")
        );
        assert_eq!(Names::new("Arm3").unwrap().snake, "arm3");
        assert_eq!(Names::new("HVACUnit").unwrap().kebab, "hvac-unit");
        assert_eq!(Names::new("CartPole2D").unwrap().snake, "cart_pole2_d");
    }

    #[test]
    fn names_that_are_not_upper_camel_case_are_refused() {
        for (bad, why) in [
            ("", "empty name"),
            ("pendulum", "does not start with an upper-case letter"),
            ("2Link", "does not start with an upper-case letter"),
            ("Cart_Pole", "contains '_'"),
            ("Cart-Pole", "contains '-'"),
            ("Pendel\u{fc}m", "contains 'ü'"),
            ("HVAC", "has no lower-case letter"),
            ("Self", "is a Rust keyword"),
        ] {
            let err = Names::new(bad).unwrap_err();
            assert!(err.contains(why), "{bad:?}: {err}");
            assert!(err.contains("UpperCamelCase"), "{bad:?}: {err}");
        }
    }

    #[test]
    fn placeholders_are_all_replaced() {
        let n = Names::new("CartPole").unwrap();
        for t in [
            ENVIRONMENT,
            PLANT_MANIFEST,
            PLANT_LIB,
            CONTROLLER_MANIFEST,
            CONTROLLER_LIB,
            SYSTEM,
        ] {
            let r = n.render(t);
            assert!(!r.contains("{{"), "{r}");
        }
        assert!(
            n.render(PLANT_MANIFEST)
                .contains("model-identifier = \"CartPolePlant\"")
        );
        assert!(
            n.render(SYSTEM)
                .contains("../target/fmu/CartPoleLearningController.fmu")
        );
    }

    const LIB: &str = "//! Docs:\n//! - [`arm2`]: arm;\n//! - [`helicopter`]: heli.\n\n\
                       pub mod arm2;\npub mod environment;\npub mod helicopter;\n\n\
                       pub use environment::{Environment, Quantity};\n\
                       pub use arm2::Arm2;\npub use helicopter::Helicopter;\n";

    #[test]
    fn lib_rs_gains_the_module_in_order() {
        let out = add_to_lib(LIB, &Names::new("Cart").unwrap());
        let want = "//! Docs:\n//! - [`arm2`]: arm;\n//! - [`helicopter`]: heli;\n\
                    //! - [`cart`]: a damped pendulum, from `cargo xtask new-environment Cart`.\n\n\
                    pub mod arm2;\npub mod cart;\npub mod environment;\npub mod helicopter;\n\n\
                    pub use environment::{Environment, Quantity};\n\
                    pub use arm2::Arm2;\npub use cart::Cart;\npub use helicopter::Helicopter;\n";
        assert_eq!(out, want);
        let last = add_to_lib(LIB, &Names::new("Zeppelin").unwrap());
        assert!(last.contains("pub use helicopter::Helicopter;\npub use zeppelin::Zeppelin;\n"));
    }

    #[test]
    fn exports_reads_modules_and_reexports() {
        let e = exports(LIB);
        for want in [
            "arm2",
            "environment",
            "Environment",
            "Quantity",
            "Arm2",
            "Helicopter",
        ] {
            assert!(e.iter().any(|x| x == want), "{want} in {e:?}");
        }
    }

    /// A throw-away workspace with just what `plan` reads.
    fn workspace() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir_all(root.join("environments/src")).unwrap();
        std::fs::write(root.join("environments/src/lib.rs"), LIB).unwrap();
        std::fs::create_dir_all(root.join("fmus/arm2-plant")).unwrap();
        std::fs::write(
            root.join("fmus/arm2-plant/Cargo.toml"),
            "[package]\nname = \"arm2-plant\"\n[package.metadata.fmu]\n\
             model-identifier = \"Arm2Plant\"\n",
        )
        .unwrap();
        std::fs::create_dir_all(root.join("fmu-plant")).unwrap();
        std::fs::write(
            root.join("fmu-plant/Cargo.toml"),
            "[package]\nname = \"fmu-plant\"\n",
        )
        .unwrap();
        std::fs::create_dir_all(root.join("systems")).unwrap();
        std::fs::write(root.join("systems/rig.ssd"), "").unwrap();
        dir
    }

    fn refusal(root: &Path, name: &str) -> String {
        let before = listing(root);
        let err = new_environment(root, name).unwrap_err().to_string();
        assert_eq!(listing(root), before, "{name}: something was written");
        assert!(err.starts_with("nothing written: "), "{err}");
        err
    }

    fn listing(root: &Path) -> Vec<(PathBuf, String)> {
        let mut out = Vec::new();
        let mut dirs = vec![root.to_path_buf()];
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(d).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() {
                    dirs.push(p);
                } else {
                    out.push((p.clone(), std::fs::read_to_string(&p).unwrap()));
                }
            }
        }
        out.sort();
        out
    }

    #[test]
    fn clashes_are_refused_and_nothing_is_written() {
        let ws = workspace();
        let root = ws.path();
        let err = refusal(root, "Arm2");
        assert!(err.contains("already declares `Arm2`"), "{err}");
        // Modules and re-exports of the crate itself.
        assert!(refusal(root, "Environment").contains("already declares"));
        assert!(refusal(root, "Quantity").contains("already declares"));
        // `Fmu` → crate `fmu-plant`, which exists at the root.
        let err = refusal(root, "Fmu");
        assert!(err.contains("fmu-plant already exists"), "{err}");
        let err = refusal(root, "Rig");
        assert!(err.contains("systems/rig.ssd already exists"), "{err}");
        // A crate elsewhere already called `arm-plant`? Not here, but an FMU id clash is.
        std::fs::write(
            root.join("fmus/arm2-plant/Cargo.toml"),
            "[package]\nname = \"arm2-plant\"\n[package.metadata.fmu]\n\
             model-identifier = \"BoatPlant\"\n",
        )
        .unwrap();
        let err = refusal(root, "Boat");
        assert!(err.contains("already builds the FMU `BoatPlant`"), "{err}");
        let err = refusal(root, "boat");
        assert!(err.contains("UpperCamelCase"), "{err}");
    }

    #[test]
    fn a_fresh_name_writes_the_six_files_and_edits_lib_rs() {
        let ws = workspace();
        let root = ws.path();
        new_environment(root, "CartPole").unwrap();
        for f in [
            "environments/src/cart_pole.rs",
            "fmus/cart-pole-plant/Cargo.toml",
            "fmus/cart-pole-plant/src/lib.rs",
            "fmus/cart-pole-controller/Cargo.toml",
            "fmus/cart-pole-controller/src/lib.rs",
            "systems/cart_pole.ssd",
        ] {
            assert!(root.join(f).is_file(), "{f}");
        }
        let lib = std::fs::read_to_string(root.join("environments/src/lib.rs")).unwrap();
        assert!(
            lib.contains("pub mod cart_pole;\n") && lib.contains("pub use cart_pole::CartPole;\n")
        );
        // A second run finds its own files.
        assert!(refusal(root, "CartPole").contains("already declares `CartPole`"));
    }
}
