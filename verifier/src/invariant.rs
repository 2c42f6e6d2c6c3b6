//! Structural checks of the verifier's own index structures (predecessor lists, packed
//! sweeps, components, groups, linear systems). Each structure is checked once where it is
//! built (with `debug_assert!`: they are built from a validated [`Mdp`] by this crate's own
//! code), so the kernels that read it can index directly.
//!
//! [`Mdp`]: safespec_compiler::mdp::Mdp

/// A broken invariant of an index structure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IndexError {
    /// An array has the wrong number of entries.
    #[error("{structure}: `{array}` has {found} entries, expected {expected}")]
    Length {
        /// The structure.
        structure: &'static str,
        /// The array.
        array: &'static str,
        /// Entries found.
        found: usize,
        /// Entries expected.
        expected: usize,
    },
    /// Compressed-row offsets that do not start at 0, decrease or do not end at the length of
    /// the array they index.
    #[error("{structure}: `{array}` is not a valid offset array at entry {at}")]
    Offsets {
        /// The structure.
        structure: &'static str,
        /// The offset array.
        array: &'static str,
        /// The first bad entry.
        at: usize,
    },
    /// An index out of range.
    #[error("{structure}: `{array}`[{at}] = {value} is out of range (must be < {limit})")]
    Index {
        /// The structure.
        structure: &'static str,
        /// The array.
        array: &'static str,
        /// Position in the array.
        at: usize,
        /// The bad index.
        value: u64,
        /// Number of valid indices.
        limit: usize,
    },
}

/// An unsigned index type of the structures (`u32` or `usize`).
pub(crate) trait AsIndex: Copy {
    /// The index, widened.
    fn index(self) -> u64;
}

impl AsIndex for u32 {
    fn index(self) -> u64 {
        u64::from(self)
    }
}

impl AsIndex for usize {
    fn index(self) -> u64 {
        self as u64
    }
}

/// Checks that `start` has `rows + 1` entries, starts at 0, never decreases and ends at `len`.
pub(crate) fn offsets<T: AsIndex>(
    structure: &'static str,
    array: &'static str,
    start: &[T],
    rows: usize,
    len: usize,
) -> Result<(), IndexError> {
    length(structure, array, start.len(), rows + 1)?;
    let mut prev = 0u64;
    for (at, &x) in start.iter().enumerate() {
        let x = x.index();
        if (at == 0 && x != 0) || x < prev {
            return Err(IndexError::Offsets { structure, array, at });
        }
        prev = x;
    }
    if prev != len as u64 {
        return Err(IndexError::Offsets { structure, array, at: rows });
    }
    Ok(())
}

/// Checks that an array has `expected` entries.
pub(crate) fn length(structure: &'static str, array: &'static str, found: usize, expected: usize) -> Result<(), IndexError> {
    if found == expected {
        Ok(())
    } else {
        Err(IndexError::Length { structure, array, found, expected })
    }
}

/// Checks that every entry of `values` is below `limit`.
pub(crate) fn indices<T: AsIndex>(structure: &'static str, array: &'static str, values: &[T], limit: usize) -> Result<(), IndexError> {
    match values.iter().enumerate().find(|&(_, &v)| v.index() >= limit as u64) {
        Some((at, &v)) => Err(IndexError::Index { structure, array, at, value: v.index(), limit }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_must_start_at_zero_grow_and_end_at_the_length() {
        assert_eq!(offsets("s", "a", &[0u32, 2, 2, 5], 3, 5), Ok(()));
        assert_eq!(offsets("s", "a", &[1u32, 2, 5], 2, 5), Err(IndexError::Offsets { structure: "s", array: "a", at: 0 }));
        assert_eq!(offsets("s", "a", &[0usize, 3, 2], 2, 2), Err(IndexError::Offsets { structure: "s", array: "a", at: 2 }));
        assert_eq!(offsets("s", "a", &[0u32, 2, 4], 2, 5), Err(IndexError::Offsets { structure: "s", array: "a", at: 2 }));
        assert!(matches!(offsets("s", "a", &[0u32, 5], 2, 5), Err(IndexError::Length { .. })));
    }

    #[test]
    fn indices_must_be_below_the_limit() {
        assert_eq!(indices("s", "a", &[0u32, 3, 1], 4), Ok(()));
        assert_eq!(indices("s", "a", &[0usize, 4], 4), Err(IndexError::Index { structure: "s", array: "a", at: 1, value: 4, limit: 4 }));
    }
}
