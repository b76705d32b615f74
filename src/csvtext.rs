//! The small hand-written CSV inputs (racing lines, curvature profiles, g-g points): the
//! column names of a header line, shared by their readers.

/// A field without surrounding blanks and double quotes.
pub(crate) fn clean(field: &str) -> &str {
    let f = field.trim();
    f.strip_prefix('"')
        .and_then(|f| f.strip_suffix('"'))
        .unwrap_or(f)
        .trim()
}

/// Column names of a header line: a byte-order mark and a leading `#` dropped, each
/// name cleaned.
pub(crate) fn header_columns(line: &str) -> Vec<String> {
    let line = line.strip_prefix('\u{feff}').unwrap_or(line);
    line.trim_start()
        .trim_start_matches('#')
        .split(',')
        .map(|c| clean(c).to_string())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_names_are_cleaned() {
        assert_eq!(header_columns("# x_m, y_m"), ["x_m", "y_m"]);
        assert_eq!(
            header_columns("\u{feff}\"a_lat_mps2\",a_p_mps2 , v_mps"),
            ["a_lat_mps2", "a_p_mps2", "v_mps"]
        );
    }
}
