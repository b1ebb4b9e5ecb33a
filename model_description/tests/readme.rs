//! The README's variable table is generated from the table; this test keeps it in step.
//! `INSCOAST_UPDATE_README=1 cargo test -p model_description --test readme` rewrites it.

const BEGIN: &str = "<!-- variable-table:begin (generated from model_description; do not edit) -->";
const END: &str = "<!-- variable-table:end -->";

#[test]
fn readme_variable_table_is_generated_from_the_table() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");
    let readme = std::fs::read_to_string(path).expect("README.md at the workspace root");
    let (Some(b), Some(e)) = (readme.find(BEGIN), readme.find(END)) else {
        panic!("README.md lacks the variable-table markers {BEGIN} … {END}");
    };
    let current = &readme[b + BEGIN.len()..e];
    let wanted = format!("\n{}", model_description::variable_table_markdown());
    if current.trim() != wanted.trim() {
        if std::env::var_os("INSCOAST_UPDATE_README").is_some() {
            let updated = format!("{}{}{}{}", &readme[..b], BEGIN, wanted, &readme[e..]);
            std::fs::write(path, updated).expect("write README.md");
        } else {
            panic!(
                "README variable table is stale: run INSCOAST_UPDATE_README=1 cargo test -p model_description --test readme"
            );
        }
    }
}
