//! A slice cut into consecutive chunks of given lengths, serially
//! ([`ChunksAt`]) or as a rayon producer ([`ParChunksAt`]): the face passes'
//! chunks (a fixed number of lane groups each) hold varying numbers of faces
//! and corner rows. Neither allocates, so the parallel passes need no list of
//! jobs.

use rayon::iter::plumbing::{bridge, Consumer, Producer, ProducerCallback, UnindexedConsumer};
use rayon::iter::{IndexedParallelIterator, ParallelIterator};

/// `slice` cut at the ascending offsets `bounds`: chunk `i` is
/// `bounds[i] − bounds[0] .. bounds[i + 1] − bounds[0]`, and
/// `bounds[last] − bounds[0]` is `slice.len()`.
pub(crate) struct ChunksAt<'a, T> {
    slice: &'a mut [T],
    bounds: &'a [usize],
}

impl<'a, T> ChunksAt<'a, T> {
    pub(crate) fn new(slice: &'a mut [T], bounds: &'a [usize]) -> Self {
        debug_assert!(bounds.is_empty() || bounds[bounds.len() - 1] - bounds[0] == slice.len());
        Self { slice, bounds }
    }

    fn chunks(&self) -> usize {
        self.bounds.len().saturating_sub(1)
    }
}

impl<'a, T> Iterator for ChunksAt<'a, T> {
    type Item = &'a mut [T];

    fn next(&mut self) -> Option<&'a mut [T]> {
        if self.chunks() == 0 {
            return None;
        }
        let (a, b) = std::mem::take(&mut self.slice).split_at_mut(self.bounds[1] - self.bounds[0]);
        self.slice = b;
        self.bounds = &self.bounds[1..];
        Some(a)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.chunks(), Some(self.chunks()))
    }
}

impl<T> DoubleEndedIterator for ChunksAt<'_, T> {
    fn next_back(&mut self) -> Option<Self::Item> {
        let n = self.chunks();
        if n == 0 {
            return None;
        }
        let len = self.bounds[n] - self.bounds[n - 1];
        let slice = std::mem::take(&mut self.slice);
        let at = slice.len() - len;
        let (a, b) = slice.split_at_mut(at);
        self.slice = a;
        self.bounds = &self.bounds[..n];
        Some(b)
    }
}

impl<T> ExactSizeIterator for ChunksAt<'_, T> {}

/// [`ChunksAt`] as an indexed parallel iterator.
pub(crate) struct ParChunksAt<'a, T>(ChunksAt<'a, T>);

impl<'a, T: Send> ParChunksAt<'a, T> {
    pub(crate) fn new(slice: &'a mut [T], bounds: &'a [usize]) -> Self {
        Self(ChunksAt::new(slice, bounds))
    }
}

impl<'a, T: Send> ParallelIterator for ParChunksAt<'a, T> {
    type Item = &'a mut [T];

    fn drive_unindexed<C: UnindexedConsumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn opt_len(&self) -> Option<usize> {
        Some(self.0.chunks())
    }
}

impl<T: Send> IndexedParallelIterator for ParChunksAt<'_, T> {
    fn len(&self) -> usize {
        self.0.chunks()
    }

    fn drive<C: Consumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn with_producer<CB: ProducerCallback<Self::Item>>(self, callback: CB) -> CB::Output {
        callback.callback(self.0)
    }
}

impl<'a, T: Send> Producer for ChunksAt<'a, T> {
    type Item = &'a mut [T];
    type IntoIter = Self;

    fn into_iter(self) -> Self {
        self
    }

    fn split_at(self, index: usize) -> (Self, Self) {
        let (a, b) = self.slice.split_at_mut(self.bounds[index] - self.bounds[0]);
        (
            ChunksAt {
                slice: a,
                bounds: &self.bounds[..=index],
            },
            ChunksAt {
                slice: b,
                bounds: &self.bounds[index..],
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_and_parallel_chunks_are_the_same_cuts() {
        let bounds = [3, 5, 5, 9, 10];
        let mut a: Vec<u32> = (0..7).collect();
        let cuts: Vec<Vec<u32>> = ChunksAt::new(&mut a, &bounds).map(|c| c.to_vec()).collect();
        assert_eq!(cuts, [vec![0, 1], vec![], vec![2, 3, 4, 5], vec![6]]);
        let back: Vec<Vec<u32>> = ChunksAt::new(&mut a, &bounds)
            .rev()
            .map(|c| c.to_vec())
            .collect();
        assert_eq!(back, cuts.iter().rev().cloned().collect::<Vec<_>>());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let par: Vec<Vec<u32>> = pool.install(|| {
            ParChunksAt::new(&mut a, &bounds)
                .with_min_len(1)
                .map(|c| c.to_vec())
                .collect()
        });
        assert_eq!(par, cuts);
        pool.install(|| {
            ParChunksAt::new(&mut a, &bounds)
                .enumerate()
                .for_each(|(i, c)| c.iter_mut().for_each(|x| *x += 10 * i as u32))
        });
        assert_eq!(a, [0, 1, 22, 23, 24, 25, 36]);
        assert_eq!(ChunksAt::new(&mut a[..0], &[4]).count(), 0);
    }
}
