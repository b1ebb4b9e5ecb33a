//! Renders the README's variable table (GitHub markdown) from the variable table.

use std::fmt::Write as _;

use crate::{Causality, VARIABLES, Variability, Variable};

/// Replaces the generated block `name` of a Markdown `text` (the lines between
/// `<!-- NAME:begin … -->` and `<!-- NAME:end -->`) with `body`; `None` if a marker is missing.
pub fn replace_block(text: &str, name: &str, body: &str) -> Option<String> {
    let begin = format!("<!-- {name}:begin");
    let end = format!("<!-- {name}:end -->");
    let b = text.find(&begin)?;
    let b_line_end = b + text[b..].find('\n')? + 1;
    let e = b_line_end + text[b_line_end..].find(&end)?;
    Some(format!("{}{body}{}", &text[..b_line_end], &text[e..]))
}

/// One markdown table row per variable, in table order:
/// name | causality | type | unit | start | range | description.
pub fn variable_table_markdown() -> String {
    table_of(VARIABLES)
}

fn table_of(vars: &[Variable]) -> String {
    let mut s = String::from(
        "| name | causality | type | unit | start | range | description |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for v in vars {
        let causality = match (v.causality, v.variability) {
            (Causality::Parameter, Variability::Tunable) => format!("{} (tunable)", v.causality),
            (c, _) => c.to_string(),
        };
        let kind = v.kind;
        let start = v.start.map(|x| x.to_string()).unwrap_or_default();
        let _ = writeln!(
            s,
            "| `{}` | {causality} | {kind} | {} | {} | {} | {} |",
            escape(v.name),
            escape(v.unit),
            escape(&start),
            v.range(),
            escape(v.description),
        );
    }
    s
}

/// Makes text safe inside a table cell: `|` escaped, line breaks folded to spaces.
fn escape(text: &str) -> String {
    text.replace('|', "\\|").replace(['\r', '\n'], " ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bound, Kind, Range, Value};

    #[test]
    fn a_block_is_replaced_between_its_markers_only() {
        let t = "a\n<!-- x:begin (generated) -->\nold\n<!-- x:end -->\nb\n";
        assert_eq!(
            replace_block(t, "x", "new\n").unwrap(),
            "a\n<!-- x:begin (generated) -->\nnew\n<!-- x:end -->\nb\n"
        );
        assert!(replace_block(t, "y", "new\n").is_none());
    }

    fn range(min: Bound, max: Bound) -> String {
        Range { min, max }.to_string()
    }

    #[test]
    fn one_row_per_variable() {
        let md = variable_table_markdown();
        let lines: Vec<_> = md.lines().collect();
        assert_eq!(lines.len(), VARIABLES.len() + 2);
        for (line, v) in lines[2..].iter().zip(VARIABLES) {
            assert!(line.starts_with(&format!("| `{}` |", v.name)), "{line}");
            // 7 cells: 8 unescaped pipes.
            let pipes = line.replace("\\|", "").matches('|').count();
            assert_eq!(pipes, 8, "{line}");
        }
    }

    #[test]
    fn ranges_read_naturally() {
        use Bound::{Exclusive as Ex, Inclusive as In, None as Free};
        assert_eq!(range(Free, Free), "");
        assert_eq!(range(Ex(0.0), Free), "> 0");
        assert_eq!(range(In(0.0), Free), "≥ 0");
        assert_eq!(range(Free, In(1.0)), "≤ 1");
        assert_eq!(range(In(0.0), In(10.0)), "[0, 10]");
        assert_eq!(range(Ex(0.0), In(1.0e5)), "(0, 100000]");
        assert_eq!(range(In(-1.5), Ex(2.0)), "[-1.5, 2)");
        let md = variable_table_markdown();
        let tau = md.lines().find(|l| l.contains("`gyro_gm_tau_s`")).unwrap();
        assert!(tau.contains("| [0.001, 1000000] |"), "{tau}");
        let lat = md.lines().find(|l| l.contains("`latitude_deg`")).unwrap();
        assert!(lat.contains("| [-89, 89] |"), "{lat}");
    }

    #[test]
    fn pipes_are_escaped() {
        let v = Variable {
            name: "x",
            value_reference: 1,
            kind: Kind::Real,
            causality: Causality::Parameter,
            variability: Variability::Tunable,
            start: Some(Value::Real(1.5)),
            unit: "m",
            min: Bound::None,
            max: Bound::None,
            allows_infinity: false,
            description: "a | b\nc",
        };
        let md = table_of(&[v]);
        let row = md.lines().nth(2).unwrap();
        assert_eq!(
            row,
            "| `x` | parameter (tunable) | Real | m | 1.5 |  | a \\| b c |"
        );
    }
}
