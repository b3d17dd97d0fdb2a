//! Collision detection: Verlet list (broad phase), exact geometry (narrow phase), contact storage.

pub mod contacts;
pub mod geom;
pub mod narrow_phase;
pub mod neighbor_list;

pub use contacts::{BODY1, ContactPoint, NO_ENTRY, PairContacts, PairIncidence, PairPoint, SlotForce, Touch, WallContacts, pair_normal_overlap};
pub use geom::ContactGeom;
pub use neighbor_list::NeighborList;

/// Most bytes a system's per-task buffers may keep from one run to the next ([`keep_small_buffers`]): the
/// drum's wall detection needs ~20 KiB, its agitator search ~8 KiB.
const TASK_BUFFERS_KEEP_MAX_BYTES: usize = 256 << 10;

/// After a parallel pass whose tasks wrote into `bufs` (one buffer per task, kept so that the next pass
/// allocates nothing: vectors allocated in the tasks and freed by the caller made them twice as slow on 2
/// threads as on 1, BENCHMARKS.md): free them all when they hold more than 256 KiB (a large run, or a
/// settled bed, where the memory matters more than these microseconds), else shrink each one holding more
/// than a quarter above its entries and 4 more (what a denser bed grew). Shrinking here, on the caller, and
/// not inside the tasks: that raised a 2.5·10⁵-grain run's peak by ~25 bytes per grain.
fn keep_small_buffers<T>(bufs: &mut Vec<Vec<T>>) {
    let bytes: usize = bufs.iter().map(|b| b.capacity() * std::mem::size_of::<T>()).sum();
    if bytes > TASK_BUFFERS_KEEP_MAX_BYTES {
        bufs.clear();
    } else {
        for b in bufs.iter_mut().filter(|b| b.capacity() > b.len() + b.len() / 4 + 4) {
            b.shrink_to(b.len() + b.len() / 8 + 2);
        }
    }
}

#[cfg(test)]
mod tests {
    /// Small buffers are kept, an oversized one shrunk to a quarter above its entries at most; buffers over
    /// the byte limit are all freed.
    #[test]
    fn task_buffers_are_kept_while_small_and_shrunk_when_oversized() {
        let mut bufs: Vec<Vec<u64>> = vec![Vec::with_capacity(1000), Vec::with_capacity(8)];
        bufs[0].extend(0..10);
        bufs[1].extend(0..8);
        super::keep_small_buffers(&mut bufs);
        assert_eq!(bufs.len(), 2);
        assert!(bufs[0].capacity() >= 10 && bufs[0].capacity() <= 10 + 10 / 4 + 4, "capacity {}", bufs[0].capacity());
        assert_eq!(bufs[0], (0..10).collect::<Vec<_>>());
        assert_eq!(bufs[1].capacity(), 8);
        let mut big: Vec<Vec<u64>> = vec![Vec::with_capacity(super::TASK_BUFFERS_KEEP_MAX_BYTES / 8 + 1)];
        super::keep_small_buffers(&mut big);
        assert!(big.is_empty());
    }
}
