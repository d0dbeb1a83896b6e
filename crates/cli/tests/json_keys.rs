//! Every key the result JSON writes is documented in docs/cli.md, so the table stays the
//! contract users' scripts read.

mod common;

use std::path::Path;

use common::{armcal, stderr};

fn documented() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/cli.md"))
        .unwrap()
}

#[test]
fn every_top_level_json_key_is_in_the_cli_docs() {
    let doc = documented();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let dir = tempfile::tempdir().unwrap();
    for scenario in [
        "zhu2019_dual_reinovo_kinematics.toml",
        "three_arm_mixed.toml",
    ] {
        let json = dir.path().join("r.json");
        let o = armcal(&[
            "run",
            root.join(scenario).to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let value: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let mut objects = vec![&value];
        objects.extend(value["comparison"].as_array().into_iter().flatten());
        for object in objects {
            for key in object.as_object().unwrap().keys() {
                assert!(
                    doc.contains(&format!("| `{key}` |")),
                    "{scenario}: key `{key}` is not in docs/cli.md's JSON table"
                );
            }
        }
    }
}
