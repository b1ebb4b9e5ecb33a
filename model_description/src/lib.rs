//! The one variable table of inscoast.
//!
//! Every parameter, input and output of the model is described here exactly once: name,
//! value reference, type, causality, variability, start value, unit, range and description.
//! From this table come the typed [`Parameters`], [`Inputs`] and [`Outputs`] structs that the
//! model library consumes and produces, the FMU's get/set dispatch, `modelDescription.xml`
//! (`xml`), the FMU's HTML documentation page (`html`) and the README's variable table
//! ([`markdown`]). It owns the text of kinds, causalities, variabilities and ranges (their
//! `Display`), so every rendering spells them alike. The crate knows no physics: it only
//! says what a variable is and which values it accepts. The renderers that need an XML
//! writer or a hash (`xml`, `html`, the GUID) sit behind the `render` feature, which the
//! model library does not enable.

#![deny(missing_docs)]

#[cfg(feature = "render")]
pub mod html;
pub mod markdown;
#[cfg(feature = "render")]
pub mod xml;

#[cfg(feature = "render")]
pub use html::documentation_html;
pub use markdown::{replace_block, variable_table_markdown};
#[cfg(feature = "render")]
pub use xml::{guid, model_description_xml};

mod table;
mod units;
mod variable;

pub use table::*;
pub use units::{BaseUnit, UNITS};
pub use variable::{
    Bound, Causality, Kind, Range, Value, ValueError, ValueText, Variability, Variable, parse_value,
};

#[cfg(test)]
mod tests;
