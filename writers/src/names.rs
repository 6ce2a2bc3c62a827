//! Name rules shared by all formats.
//!
//! Fluent zone names and OpenFOAM patch names end up as bare words in files
//! parsed by whitespace- and parenthesis-delimited lexers, so we accept only a
//! conservative identifier alphabet that both (and VTK array names) accept.

use crate::error::ModelError;
use crate::model::Mesh2d;

/// Names the writers generate themselves, which user names must not shadow:
/// the Fluent interior face zone, the OpenFOAM empty patch and the VTK zone
/// array.
pub const RESERVED_NAMES: [&str; 3] = ["default-interior", "frontAndBack", "zone"];

/// True for `[A-Za-z_][A-Za-z0-9_.-]*`.
pub fn is_valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    let first_ok = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    first_ok && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

fn check_one<'a>(
    what: &'static str,
    name: &'a str,
    seen: &mut Vec<&'a str>,
) -> Result<(), ModelError> {
    if !is_valid_name(name) {
        return Err(ModelError::InvalidName {
            what,
            name: name.to_string(),
        });
    }
    if RESERVED_NAMES.contains(&name) {
        return Err(ModelError::ReservedName {
            name: name.to_string(),
        });
    }
    seen.push(name);
    Ok(())
}

fn first_duplicate(mut names: Vec<&str>) -> Result<(), ModelError> {
    names.sort_unstable();
    match names.windows(2).find(|w| w[0] == w[1]) {
        Some(w) => Err(ModelError::DuplicateName {
            name: w[0].to_string(),
        }),
        None => Ok(()),
    }
}

/// Patch and zone names share one namespace (Fluent zones); field names
/// another (VTK arrays).
pub(crate) fn check_names(m: &Mesh2d) -> Result<(), ModelError> {
    let mut zones_and_patches = Vec::new();
    for p in &m.patches {
        check_one("patch", &p.name, &mut zones_and_patches)?;
    }
    for z in &m.zones {
        check_one("zone", &z.name, &mut zones_and_patches)?;
    }
    let mut fields = Vec::new();
    for f in &m.cell_fields {
        check_one("field", &f.name, &mut fields)?;
    }
    first_duplicate(zones_and_patches)?;
    first_duplicate(fields)
}
