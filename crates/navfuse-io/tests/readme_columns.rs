//! The README's solution column tables are the schema's: every column of
//! `navfuse_io::schema` appears, in file order, with its unit and meaning, and no other.
//! `NAVFUSE_BLESS=1 cargo test -p navfuse-io --test readme_columns` writes the tables from the
//! schema between their markers.

use navfuse_io::schema::{self, Column};
use std::path::PathBuf;

const SECTIONS: [(&str, &[Column]); 2] = [
    ("solution", &schema::SOLUTION),
    ("calibration", &schema::CALIBRATION),
];

fn readme() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../README.md")
}

fn begin(section: &str) -> String {
    format!("<!-- columns: {section} (generated from crates/navfuse-io/src/schema.rs) -->")
}

const END: &str = "<!-- end of columns -->";

/// How the README writes a unit.
fn unit(u: &str) -> &str {
    if u.is_empty() {
        "text"
    } else {
        u
    }
}

/// The table as the schema gives it.
fn table(cols: &[Column]) -> String {
    let mut t = String::from("| column | unit | meaning |\n|---|---|---|\n");
    for c in cols {
        t.push_str(&format!(
            "| `{}` | {} | {} |\n",
            c.name,
            unit(c.unit),
            c.doc
        ));
    }
    t
}

/// The README text between a section's markers, with the byte range it occupies.
fn between(text: &str, section: &str) -> Option<(usize, usize)> {
    let b = text.find(&begin(section))? + begin(section).len() + 1;
    let e = b + text[b..].find(END)?;
    Some((b, e))
}

/// (name, unit) of each table row in `t`.
fn rows(t: &str) -> Vec<(String, String)> {
    t.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l
                .trim()
                .trim_matches('|')
                .split('|')
                .map(str::trim)
                .collect();
            let name = cells.first()?.strip_prefix('`')?.strip_suffix('`')?;
            Some((name.to_string(), cells.get(1).unwrap_or(&"").to_string()))
        })
        .collect()
}

#[test]
fn readme_documents_every_solution_column_with_its_unit() {
    let path = readme();
    let mut text = std::fs::read_to_string(&path).expect("README.md");
    if std::env::var_os("NAVFUSE_BLESS").is_some() {
        for (section, cols) in SECTIONS {
            let (b, e) = between(&text, section)
                .unwrap_or_else(|| panic!("README: no markers for the {section} columns"));
            text.replace_range(b..e, &table(cols));
        }
        std::fs::write(&path, &text).expect("write README.md");
    }
    for (section, cols) in SECTIONS {
        let (b, e) = between(&text, section).unwrap_or_else(|| {
            panic!(
                "README: the {section} column table is not between `{}` and `{END}`",
                begin(section)
            )
        });
        let found = rows(&text[b..e]);
        let expected: Vec<(String, String)> = cols
            .iter()
            .map(|c| (c.name.to_string(), unit(c.unit).to_string()))
            .collect();
        for (name, u) in &found {
            match expected.iter().find(|(n, _)| n == name) {
                None => panic!("README lists `{name}`, which is not a {section} column"),
                Some((_, eu)) => assert_eq!(u, eu, "README: the unit of `{name}`"),
            }
        }
        for (name, _) in &expected {
            assert!(
                found.iter().any(|(n, _)| n == name),
                "README: the {section} column `{name}` is not documented"
            );
        }
        assert_eq!(
            found, expected,
            "README: the {section} columns out of file order"
        );
        assert_eq!(
            &text[b..e],
            table(cols),
            "README: the {section} column table differs from the schema's meanings \
             (NAVFUSE_BLESS=1 writes it)"
        );
    }
}

/// The check above can fail: a table missing a column, with a wrong unit or an extra column.
#[test]
fn the_check_sees_a_missing_an_extra_and_a_wrong_unit() {
    let good = table(&schema::SOLUTION);
    assert_eq!(rows(&good).len(), schema::SOLUTION.len());
    let missing = good.replace("| `yaw_deg` | deg |", "| yaw | deg |");
    assert_eq!(rows(&missing).len(), schema::SOLUTION.len() - 1);
    let wrong_unit = good.replace("| `yaw_deg` | deg |", "| `yaw_deg` | rad |");
    assert!(rows(&wrong_unit).contains(&("yaw_deg".into(), "rad".into())));
    let extra = format!("{good}| `yaw_rad` | rad | yaw |\n");
    assert_eq!(rows(&extra).last(), Some(&("yaw_rad".into(), "rad".into())));
}
