//! How the record path splits one update's setup jobs into batches and dispatches: a pure
//! function of the jobs and the casters' triangle counts, so it is tested on its own.
//!
//! A job is a (caster, map) pair. Jobs go to batches of at most `limit` records (a caster
//! larger than that gets a batch of its own); consecutive jobs of one caster in one batch form a
//! run, set up by one dispatch of `triangles × count` threads. The runs' maps are laid out in
//! run order, so a thread finds its map at `first + thread / triangles`.

use std::ops::Range;

/// Consecutive jobs of one caster in one batch: one setup dispatch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Run {
    /// The caster (an index into the update's casters).
    pub(crate) caster: usize,
    /// The batch the run's records go to.
    pub(crate) batch: u32,
    /// Where the run's maps start in [`Batches::maps`].
    pub(crate) first: u32,
    /// Maps in the run.
    pub(crate) count: u32,
    /// The caster's triangles.
    pub(crate) triangles: u32,
}

/// The jobs of one update, split.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Batches {
    /// Per batch, the range of its runs in [`Self::runs`]; at least one batch (an update with
    /// no job still clears).
    pub(crate) batches: Vec<Range<usize>>,
    /// The runs, batch by batch.
    pub(crate) runs: Vec<Run>,
    /// The map (the job's index into the update's maps) of every job, in run order.
    pub(crate) maps: Vec<usize>,
    /// The most records one batch can hold (the scratch it needs).
    pub(crate) peak: u64,
}

/// The GPU-driven update's one batch: every caster of `casters` (those with triangles)
/// against all `maps` maps, laid out once (the setup culls each pair on the GPU, so the CPU's
/// work grows with the casters, not with the pairs). The runs go window by window (`window`
/// maps each, the setup's uniform window), every caster in each, so that one dispatch per
/// geometry binding takes a window's runs. `peak` is every pair, saturating: the caller caps
/// its record slots and lets the overflow take the direct test.
pub(crate) fn every_map(
    casters: usize,
    maps: usize,
    window: usize,
    triangles: impl Fn(usize) -> u64,
) -> Batches {
    let runs: Vec<Run> = (0..maps)
        .step_by(window.max(1))
        .flat_map(|first| {
            let count = window.min(maps - first) as u32;
            (0..casters)
                .filter(|&c| triangles(c) > 0)
                .map(move |caster| (caster, first, count))
        })
        .map(|(caster, first, count)| Run {
            caster,
            batch: 0,
            first: first as u32,
            count,
            triangles: triangles(caster) as u32,
        })
        .collect();
    let peak = runs.iter().fold(0u64, |sum, r| {
        sum.saturating_add((r.triangles as u64).saturating_mul(r.count as u64))
    });
    Batches {
        batches: std::iter::once(0..runs.len()).collect(),
        runs,
        maps: (0..maps).collect(),
        peak,
    }
}

/// Splits `jobs` (caster, map) into batches of at most `limit` records, where caster `i` has
/// `triangles(i)` triangles; jobs of one caster should be consecutive (the caller sorts them),
/// or a caster's runs multiply.
pub(crate) fn split_jobs(jobs: &[(usize, usize)], triangles: impl Fn(usize) -> u64, limit: u64) -> Batches {
    let mut batches: Vec<Range<usize>> = Vec::new();
    let mut runs: Vec<Run> = Vec::with_capacity(jobs.len());
    let mut maps: Vec<usize> = Vec::with_capacity(jobs.len());
    let (mut start, mut used, mut peak) = (0usize, 0u64, 0u64);
    for (j, &(caster, map)) in jobs.iter().enumerate() {
        let t = triangles(caster);
        if used > 0 && used + t > limit {
            batches.push(start..runs.len());
            start = runs.len();
            used = 0;
        }
        let batch = batches.len() as u32;
        let extends = j > 0 && jobs[j - 1].0 == caster && runs.len() > start;
        match runs.last_mut() {
            Some(run) if extends => run.count += 1,
            _ => runs.push(Run {
                caster,
                batch,
                first: maps.len() as u32,
                count: 1,
                triangles: t as u32,
            }),
        }
        maps.push(map);
        used += t;
        peak = peak.max(used);
    }
    if start < runs.len() || batches.is_empty() {
        batches.push(start..runs.len());
    }
    Batches {
        batches,
        runs,
        maps,
        peak,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The GPU-driven batch: one run per caster with triangles, over every map, laid out once.
    #[test]
    fn every_map_is_one_batch_of_a_run_per_caster_and_window() {
        let tris = [3u64, 0, 5];
        let b = every_map(3, 4, 8, |c| tris[c]);
        assert_eq!(b.batches.len(), 1);
        assert_eq!(b.batches[0], 0..2);
        assert_eq!(b.maps, vec![0, 1, 2, 3]);
        let runs = |b: &Batches| {
            b.runs
                .iter()
                .map(|r| (r.caster, r.first, r.count, r.triangles))
                .collect::<Vec<_>>()
        };
        assert_eq!(runs(&b), vec![(0, 0, 4, 3), (2, 0, 4, 5)]);
        assert_eq!(b.peak, (3 + 5) * 4);
        // Windows of 3 maps: window by window, every caster in each, the last one short.
        let cut = every_map(3, 4, 3, |c| tris[c]);
        assert_eq!(
            runs(&cut),
            vec![(0, 0, 3, 3), (2, 0, 3, 5), (0, 3, 1, 3), (2, 3, 1, 5)]
        );
        assert_eq!(cut.peak, (3 + 5) * 4);
        // No maps: no runs, still one batch (an update with nothing to draw still clears).
        let none = every_map(3, 0, 8, |c| tris[c]);
        assert_eq!(
            (none.batches.len(), none.batches[0].clone(), none.runs.len()),
            (1, 0..0, 0)
        );
    }

    /// Every job lands in exactly one run, in order, and each batch holds at most `limit`
    /// records unless it is one caster's alone.
    fn check(jobs: &[(usize, usize)], tris: &[u64], limit: u64) -> Batches {
        let b = split_jobs(jobs, |i| tris[i], limit);
        assert_eq!(b.maps, jobs.iter().map(|j| j.1).collect::<Vec<_>>());
        let mut next = 0u32;
        for (bi, range) in b.batches.iter().enumerate() {
            let runs = &b.runs[range.clone()];
            let records: u64 = runs.iter().map(|r| r.triangles as u64 * r.count as u64).sum();
            assert!(
                records <= limit || runs.len() == 1 && runs[0].count == 1,
                "batch {bi}: {records}"
            );
            assert!(records <= b.peak);
            for r in runs {
                assert_eq!(r.batch, bi as u32);
                assert_eq!(r.first, next, "runs cover the jobs in order");
                for k in 0..r.count {
                    assert_eq!(jobs[(r.first + k) as usize].0, r.caster);
                }
                next += r.count;
            }
        }
        assert_eq!(next as usize, jobs.len());
        b
    }

    #[test]
    fn no_job_is_one_empty_batch() {
        let b = check(&[], &[], 8);
        assert_eq!(b.batches, vec![0..0]);
        assert_eq!(b.peak, 0);
    }

    #[test]
    fn one_casters_maps_are_one_run() {
        let b = check(&[(0, 0), (0, 1), (0, 2), (1, 0)], &[2, 3], 100);
        assert_eq!(b.batches.len(), 1);
        assert_eq!(b.runs.len(), 2);
        assert_eq!((b.runs[0].count, b.runs[1].count), (3, 1));
        assert_eq!(b.peak, 2 * 3 + 3);
    }

    #[test]
    fn a_full_batch_starts_the_next_and_splits_the_run() {
        // 4 triangles a map, 10 records a batch: two maps fit, the third starts batch 1.
        let b = check(&[(0, 0), (0, 1), (0, 2), (0, 3), (0, 4)], &[4], 10);
        assert_eq!(b.batches.len(), 3);
        assert_eq!(b.runs.iter().map(|r| r.count).collect::<Vec<_>>(), vec![2, 2, 1]);
        assert_eq!(b.peak, 8);
    }

    #[test]
    fn a_caster_over_the_limit_gets_a_batch_of_its_own() {
        let b = check(&[(0, 0), (1, 0), (2, 0)], &[3, 50, 3], 10);
        assert_eq!(b.batches.len(), 3);
        assert_eq!(b.peak, 50);
    }

    #[test]
    fn empty_casters_take_no_room() {
        let b = check(&[(0, 0), (1, 0), (1, 1)], &[0, 5], 5);
        assert_eq!(b.batches.len(), 2);
        assert_eq!(b.runs[0].triangles, 0);
    }
}
