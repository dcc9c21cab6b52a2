//! Tab-separated spectral tables, resampled onto the visible grid.
//!
//! The format of the files in `patina-core/data/optics/`: lines starting with `#` are comments
//! (the source, licence and conversions); the first other line names the columns, one of which
//! is `wavelength_nm`; every following line holds one number per column, wavelengths strictly
//! increasing. `NaN` marks a deleted measurement (as the USGS library's `-1.23e34`) and is
//! skipped. Each requested column is linearly interpolated onto the [`BANDS`] wavelengths, which
//! the table must span.
//!
//! Reading streams the text once and keeps only two rows, so it needs no allocation.
//!
//! ```
//! use patina_core::optics::{tsv, wavelength_nm};
//!
//! let text = "# a grey\nwavelength_nm\treflectance\n370\t0.5\n790\t0.7\n";
//! let [r] = tsv::read_columns(text, ["reflectance"])?;
//! assert!((r[0] - (0.5 + 0.2 * (wavelength_nm(0) - 370.0) / 420.0)).abs() < 1e-6);
//! # Ok::<(), patina_core::optics::tsv::TsvError>(())
//! ```

use super::{wavelength_nm, Bands, BANDS};
use core::fmt;

/// The name of the wavelength column.
pub const WAVELENGTH_COLUMN: &str = "wavelength_nm";

/// Most columns a table may have.
pub const MAX_COLUMNS: usize = 16;

/// What is wrong with a table, and where (1-based line numbers, as an editor shows them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TsvError {
    /// No header line (the first line that is not a `#` comment).
    NoHeader,
    /// The header has no column of this name.
    MissingColumn(&'static str),
    /// The header has more than [`MAX_COLUMNS`] columns.
    TooManyColumns {
        /// Line of the header.
        line: usize,
    },
    /// A field is not a number.
    NotANumber {
        /// Line of the field.
        line: usize,
        /// 1-based column of the field.
        column: usize,
    },
    /// A row has a different number of fields than the header.
    FieldCount {
        /// Line of the row.
        line: usize,
        /// Fields found.
        found: usize,
        /// Fields the header names.
        expected: usize,
    },
    /// A wavelength is not greater than the one before it.
    NotIncreasing {
        /// Line of the row.
        line: usize,
        /// Its wavelength, nm.
        wavelength_nm: f32,
    },
    /// The column's valid rows do not span 380-780 nm.
    DoesNotSpan {
        /// The column.
        column: &'static str,
        /// First wavelength with a value, nm (NaN if none).
        first_nm: f32,
        /// Last wavelength with a value, nm (NaN if none).
        last_nm: f32,
    },
}

impl fmt::Display for TsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TsvError::NoHeader => write!(f, "no header line (column names) in the table"),
            TsvError::MissingColumn(c) => write!(f, "the header has no column `{c}`"),
            TsvError::TooManyColumns { line } => {
                write!(f, "line {line}: more than {MAX_COLUMNS} columns")
            }
            TsvError::NotANumber { line, column } => {
                write!(f, "line {line}, column {column}: not a number")
            }
            TsvError::FieldCount {
                line,
                found,
                expected,
            } => write!(f, "line {line}: {found} fields, the header names {expected}"),
            TsvError::NotIncreasing {
                line,
                wavelength_nm,
            } => write!(
                f,
                "line {line}: wavelength {wavelength_nm} nm is not greater than the one before"
            ),
            TsvError::DoesNotSpan {
                column,
                first_nm,
                last_nm,
            } => write!(
                f,
                "column `{column}` has values from {first_nm} to {last_nm} nm, which does not span 380-780 nm"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for TsvError {}

/// The named columns of `text`, each resampled onto the [`BANDS`] wavelengths.
///
/// # Errors
///
/// [`TsvError`] naming the line and column of the first problem.
pub fn read_columns<const C: usize>(
    text: &str,
    names: [&'static str; C],
) -> Result<[Bands; C], TsvError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty());
    let (header_line, header) = lines.next().ok_or(TsvError::NoHeader)?;
    let field_count = header.split('\t').count();
    if field_count > MAX_COLUMNS {
        return Err(TsvError::TooManyColumns { line: header_line });
    }
    let column_of = |name: &'static str| {
        header
            .split('\t')
            .position(|h| h.trim() == name)
            .ok_or(TsvError::MissingColumn(name))
    };
    let wavelength_column = column_of(WAVELENGTH_COLUMN)?;
    let mut columns = [0usize; C];
    for (slot, name) in columns.iter_mut().zip(names) {
        *slot = column_of(name)?;
    }

    let mut out = [[0.0f32; BANDS]; C];
    // Per requested column: the last valid (wavelength, value) and the next band to fill.
    let mut previous = [None::<(f32, f32)>; C];
    let mut first_valid = [f32::NAN; C];
    let mut next_band = [0usize; C];
    let mut last_wavelength = f32::NEG_INFINITY;
    for (line, row) in lines {
        let mut fields = [f32::NAN; MAX_COLUMNS];
        let mut found = 0;
        for (i, field) in row.split('\t').enumerate() {
            if i < MAX_COLUMNS {
                fields[i] = field
                    .trim()
                    .parse::<f32>()
                    .map_err(|_| TsvError::NotANumber {
                        line,
                        column: i + 1,
                    })?;
            }
            found += 1;
        }
        if found != field_count {
            return Err(TsvError::FieldCount {
                line,
                found,
                expected: field_count,
            });
        }
        let wavelength = fields[wavelength_column];
        if wavelength.is_nan() || wavelength <= last_wavelength {
            return Err(TsvError::NotIncreasing {
                line,
                wavelength_nm: wavelength,
            });
        }
        last_wavelength = wavelength;
        for c in 0..C {
            let value = fields[columns[c]];
            if !value.is_finite() {
                continue; // a deleted measurement
            }
            if let Some((w0, v0)) = previous[c] {
                while next_band[c] < BANDS && wavelength_nm(next_band[c]) <= wavelength {
                    let band = wavelength_nm(next_band[c]);
                    // A row on a band is taken as it is, without interpolation's rounding.
                    out[c][next_band[c]] = if band == wavelength {
                        value
                    } else {
                        v0 + (band - w0) / (wavelength - w0) * (value - v0)
                    };
                    next_band[c] += 1;
                }
            } else {
                first_valid[c] = wavelength;
                if wavelength == wavelength_nm(0) {
                    out[c][0] = value;
                    next_band[c] = 1;
                }
            }
            previous[c] = Some((wavelength, value));
        }
    }
    for c in 0..C {
        let starts = first_valid[c] <= wavelength_nm(0);
        if !starts || next_band[c] < BANDS {
            return Err(TsvError::DoesNotSpan {
                column: names[c],
                first_nm: first_valid[c],
                last_nm: previous[c].map_or(f32::NAN, |(w, _)| w),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_linearly_between_rows_and_skips_nan() {
        let text = "# c\n\nwavelength_nm\tn\tk\n300\t1\t2\n500\tNaN\t4\n800\t4\t7\n";
        let [n, k] = read_columns(text, ["n", "k"]).unwrap();
        // n: from (300, 1) straight to (800, 4), the NaN row skipped.
        assert!((n[0] - (1.0 + 3.0 * 80.0 / 500.0)).abs() < 1e-6);
        // k: 500 nm is band 24, exactly the row's value.
        assert!((k[24] - 4.0).abs() < 1e-6);
        assert!((k[BANDS - 1] - (4.0 + 3.0 * 280.0 / 300.0)).abs() < 1e-5);
    }

    #[test]
    fn a_table_that_starts_exactly_at_380_and_ends_at_780_is_read() {
        let text = "wavelength_nm\tr\n380\t0.25\n780\t0.75\n";
        let [r] = read_columns(text, ["r"]).unwrap();
        assert_eq!(r[0], 0.25);
        assert_eq!(r[BANDS - 1], 0.75);
        assert!((r[40] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn errors_name_line_and_column() {
        let bad = "wavelength_nm\tr\n370\t0.1\n400\tx\n";
        assert_eq!(
            read_columns(bad, ["r"]),
            Err(TsvError::NotANumber { line: 3, column: 2 })
        );
        let short = "# one\nwavelength_nm\tr\n370\t0.1\t9\n";
        assert_eq!(
            read_columns(short, ["r"]),
            Err(TsvError::FieldCount {
                line: 3,
                found: 3,
                expected: 2
            })
        );
        let order = "wavelength_nm\tr\n500\t0.1\n400\t0.1\n";
        assert!(matches!(
            read_columns(order, ["r"]),
            Err(TsvError::NotIncreasing { line: 3, .. })
        ));
        let missing = "wavelength_nm\tr\n370\t0.1\n";
        assert_eq!(
            read_columns(missing, ["k"]),
            Err(TsvError::MissingColumn("k"))
        );
        let narrow = "wavelength_nm\tr\n400\t0.1\n790\t0.1\n";
        assert!(matches!(
            read_columns(narrow, ["r"]),
            Err(TsvError::DoesNotSpan { first_nm, .. }) if first_nm == 400.0
        ));
        assert_eq!(read_columns("# only\n", ["r"]), Err(TsvError::NoHeader));
    }
}
