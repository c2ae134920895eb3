//! Typed handles for the entities of the tissue, and orientation signs.

use serde::{Deserialize, Serialize};
use std::fmt;

macro_rules! id_type {
    ($(#[$doc:meta])* $name:ident, $prefix:literal) => {
        $(#[$doc])*
        #[repr(transparent)]
        #[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        pub struct $name(pub u32);

        impl $name {
            /// The handle's slot in the dense arrays indexed by this kind of entity.
            #[inline(always)]
            pub fn idx(self) -> usize {
                self.0 as usize
            }
            /// The handle of slot `i`.
            #[inline(always)]
            pub fn from_idx(i: usize) -> Self {
                debug_assert!(i < u32::MAX as usize);
                Self(i as u32)
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($prefix, "{}"), self.0)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($prefix, "{}"), self.0)
            }
        }
    };
}

id_type!(
    /// A vertex: a point where (in a valid tissue) four edges and four regions meet.
    VertexId,
    "vertex "
);
id_type!(
    /// An oriented edge (tail → head).
    EdgeId,
    "edge "
);
id_type!(
    /// A polygonal face: a closed loop of oriented edges.
    FaceId,
    "face "
);
id_type!(
    /// A real cell: a closed surface of signed faces.
    CellId,
    "cell "
);

/// An orientation sign: `s` (head/tail), `σ` (edge along/against its face) or
/// `Σ` (face normal out of/into a cell) in the notation of the Graph Vertex Model.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, Serialize, Deserialize)]
pub enum Sign {
    /// `+1`: head of the edge, loop along the edge, normal out of the cell.
    Pos,
    /// `−1`: tail of the edge, loop against the edge, normal into the cell.
    Neg,
}

impl Sign {
    /// The sign as `±1.0`.
    #[inline(always)]
    pub fn f(self) -> f64 {
        match self {
            Sign::Pos => 1.0,
            Sign::Neg => -1.0,
        }
    }
    /// The opposite sign.
    #[inline(always)]
    pub fn flip(self) -> Sign {
        match self {
            Sign::Pos => Sign::Neg,
            Sign::Neg => Sign::Pos,
        }
    }
    /// `Pos` for `true`, `Neg` for `false`.
    #[inline(always)]
    pub fn from_bool(pos: bool) -> Sign {
        if pos {
            Sign::Pos
        } else {
            Sign::Neg
        }
    }
    /// Product of two signs.
    #[inline(always)]
    pub fn times(self, other: Sign) -> Sign {
        Sign::from_bool(self == other)
    }
}

/// A region of space bounded by faces: a real cell or the exterior, which every
/// topological rule treats as one more (virtual) cell.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug, Serialize, Deserialize)]
pub enum Region {
    /// A real cell.
    Cell(CellId),
    /// The outside of the tissue, a virtual cell (docs/model.md §1).
    Exterior,
}

impl Region {
    /// The cell, or `None` for the exterior.
    pub fn cell(self) -> Option<CellId> {
        match self {
            Region::Cell(c) => Some(c),
            Region::Exterior => None,
        }
    }
    /// Whether this is the exterior.
    pub fn is_exterior(self) -> bool {
        matches!(self, Region::Exterior)
    }
}

impl fmt::Display for Region {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Region::Cell(c) => write!(f, "{c}"),
            Region::Exterior => write!(f, "the exterior"),
        }
    }
}
