//! The option reference in `docs/cli.md` is generated from the library's one table of option
//! docs (`radiosity::options::OPTIONS`) and the scene file's defaults: this test fails when they
//! drift apart, and prints the table to paste.

use radiosity::options::{OPTIONS, Stage};
use radiosity::scene::Settings;

fn settings_table() -> String {
    let defaults = toml::Table::try_from(Settings::default()).expect("settings serialize");
    let mut table = String::from("| key | default | stage | meaning |\n| --- | --- | --- | --- |\n");
    for o in OPTIONS {
        let default = match defaults.get(o.key) {
            // Settings are f32: print them as such, not as the f64 TOML widens them to.
            Some(toml::Value::Float(f)) => (*f as f32).to_string(),
            Some(v) => v.to_string(),
            None => panic!("no default for `{}`", o.key),
        };
        let stage = match o.stage {
            Stage::Mesh => "mesh",
            Stage::Solve => "solve",
            Stage::Display => "display",
        };
        table += &format!("| `{}` | {default} | {stage} | {} |\n", o.key, o.help);
    }
    table
}

#[test]
fn every_scene_setting_has_one_documented_option() {
    let defaults = toml::Table::try_from(Settings::default()).unwrap();
    for key in defaults.keys() {
        assert!(
            OPTIONS.iter().any(|o| o.key == key),
            "`{key}` has no entry in options::OPTIONS"
        );
    }
    assert_eq!(defaults.len(), OPTIONS.len(), "every option is a key of [settings]");
}

#[test]
fn docs_cli_holds_the_generated_settings_table() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/cli.md");
    let doc = std::fs::read_to_string(path).expect("docs/cli.md");
    let table = settings_table();
    assert!(
        doc.contains(&table),
        "docs/cli.md's `[settings]` table is out of date; replace it with:\n\n{table}"
    );
}
