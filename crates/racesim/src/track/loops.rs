//! Loop removal for offset curves in near-linear time.
//!
//! Same result as the plain algorithm (documented on [`remove_loops`]): repeatedly find the
//! first self-crossing in order from the ring's start, split the ring there into two closed
//! pieces joined at the crossing point, keep the longer one (which starts at the crossing).
//! Done from scratch that is O(n^2) per crossing; here it is O(n log n) overall:
//! - the ring is a linked list, so a cut costs what it removes;
//! - the segments are filed once in a uniform grid by the cells they pass through; a segment
//!   shortened by a cut stays filed under its original (covering) cells;
//! - a segment checked and found crossing nothing is marked clean and skipped until a cut
//!   changes it or a segment crossing it, so each scan resumes at the first unchecked segment.
//!
//! Every crossing is decided by [`segment_crossing`](crate::geometry::p64::segment_crossing), the same predicate the plain algorithm
//! uses, and piece lengths are summed in its order, so both cut at the same places and keep
//! the same pieces. The piece with more vertices is measured as the ring's length minus the
//! other, and summed in full only when the two are within rounding of a tie.

use super::crossing::{crossing, hyp, lerp, CellIndex};
use crate::geometry::p64::point_segment_distance;
use crate::geometry::p64::P64;
use std::collections::BTreeSet;

const NONE: u32 = u32::MAX;

/// Two pieces whose lengths (one derived from the ring's length) differ by less than this
/// fraction of their sum are both summed in full, so a tie is decided as the plain algorithm
/// decides it.
const NEAR_TIE_REL: f64 = 1e-9;

/// A closed polyline as a linked list of vertices, each owning its outgoing segment.
struct Ring {
    pos: Vec<P64>,
    next: Vec<u32>,
    prev: Vec<u32>,
    alive: Vec<bool>,
    /// Cyclic order key: along the ring from the head, ranks increase (mod `modulus`).
    rank: Vec<u32>,
    /// Live vertex holding each rank.
    at_rank: Vec<u32>,
    modulus: u32,
    /// Grid filing of the vertex's segment (a filed segment that covers it).
    reg: Vec<u32>,
    /// Live vertex whose segment is filed under each filing.
    owner: Vec<u32>,
    /// The segment each filing was filed as.
    filed: Vec<(P64, P64)>,
    head: u32,
    live: usize,
    /// Ranks of the vertices whose segments may cross another.
    dirty: BTreeSet<u32>,
    /// The original segments, filed by cell.
    index: CellIndex,
    /// Reused candidate list.
    scratch: Vec<u32>,
    /// Sum of the live segments' lengths.
    total: f64,
}

impl Ring {
    fn new(pts: &[P64]) -> Ring {
        let n = pts.len();
        let next: Vec<u32> = (0..n).map(|i| ((i + 1) % n) as u32).collect();
        let prev: Vec<u32> = (0..n).map(|i| ((i + n - 1) % n) as u32).collect();
        let total: f64 = (0..n).map(|i| hyp(pts[i], pts[(i + 1) % n])).sum();
        let segments: Vec<(P64, P64)> = (0..n).map(|i| (pts[i], pts[(i + 1) % n])).collect();

        Ring {
            pos: pts.to_vec(),
            next,
            prev,
            alive: vec![true; n],
            rank: (0..n as u32).collect(),
            at_rank: (0..n as u32).collect(),
            modulus: n as u32,
            reg: (0..n as u32).collect(),
            owner: (0..n as u32).collect(),
            head: 0,
            live: n,
            dirty: (0..n as u32).collect(),
            index: CellIndex::new(&segments),
            filed: segments,
            scratch: Vec::new(),
            total,
        }
    }

    fn seg(&self, v: u32) -> (P64, P64) {
        (
            self.pos[v as usize],
            self.pos[self.next[v as usize] as usize],
        )
    }

    fn seg_len(&self, v: u32) -> f64 {
        let (a, b) = self.seg(v);
        hyp(a, b)
    }

    /// Position of `v` along the ring from the head, as an order key.
    fn order(&self, v: u32) -> u32 {
        let h = self.rank[self.head as usize];
        (self.rank[v as usize] + self.modulus - h) % self.modulus
    }

    /// Calls `f(w, t)` for every live segment `w` not adjacent to `v`'s that crosses it, at
    /// parameter `t` along `v`'s segment (the plain algorithm's bounding-box test, then
    /// [`segment_crossing`](crate::geometry::p64::segment_crossing)).
    fn for_crossings(&mut self, v: u32, mut f: impl FnMut(&Ring, u32, f64)) {
        let (a, b) = self.seg(v);
        let mut candidates = std::mem::take(&mut self.scratch);
        self.index.candidates(a, b, &mut candidates);
        for &r in &candidates {
            let w = self.owner[r as usize];
            if w == NONE || w == v || w == self.next[v as usize] || self.next[w as usize] == v {
                continue;
            }
            let (c, d) = self.seg(w);
            if let Some(t) = crossing(a, b, c, d) {
                f(self, w, t);
            }
        }
        self.scratch = candidates;
    }

    /// The crossing of `v`'s segment with a later segment nearest `v`'s start (the first
    /// such segment on a tie): `(w, point)`.
    fn first_crossing(&mut self, v: u32) -> Option<(u32, P64)> {
        let ov = self.order(v);
        let mut best: Option<(f64, u32, u32)> = None;
        self.for_crossings(v, |ring, w, t| {
            let ow = ring.order(w);
            if ow > ov && best.is_none_or(|(bt, bo, _)| t < bt || (t == bt && ow < bo)) {
                best = Some((t, ow, w));
            }
        });
        let (t, _, w) = best?;
        let (a, b) = self.seg(v);
        Some((w, lerp(a, b, t)))
    }

    /// Files `v`'s segment anew when its filing no longer covers it. A cut's new segment is
    /// part of a cut one, except where a near-parallel pair's crossing point lies off one of
    /// them (rounding); then it is filed by itself.
    fn refile_if_uncovered(&mut self, v: u32) {
        let (a, b) = self.seg(v);
        let (fa, fb) = self.filed[self.reg[v as usize] as usize];
        let tol = 0.5 * self.index.reach();
        if point_segment_distance(a, fa, fb) <= tol && point_segment_distance(b, fa, fb) <= tol {
            return;
        }
        let r = self.filed.len() as u32;
        self.filed.push((a, b));
        self.owner.push(NONE);
        self.index.file(r, a, b);
        self.refile(v, r);
    }

    /// Marks `v` and every segment crossing it as unchecked.
    fn touch(&mut self, v: u32) {
        self.dirty.insert(self.rank[v as usize]);
        let mut crossing = Vec::new();
        self.for_crossings(v, |_, w, _| crossing.push(w));
        for w in crossing {
            self.dirty.insert(self.rank[w as usize]);
        }
    }

    fn kill(&mut self, v: u32) {
        let vi = v as usize;
        self.alive[vi] = false;
        let r = self.rank[vi];
        self.dirty.remove(&r);
        if self.at_rank[r as usize] == v {
            self.at_rank[r as usize] = NONE;
        }
        if self.owner[self.reg[vi] as usize] == v {
            self.owner[self.reg[vi] as usize] = NONE;
        }
        self.live -= 1;
    }

    /// Kills the vertices from `from` to `to` inclusive, along the ring.
    fn kill_run(&mut self, from: u32, to: u32) {
        let mut v = from;
        loop {
            let nx = self.next[v as usize];
            self.kill(v);
            if v == to {
                break;
            }
            v = nx;
        }
    }

    fn link(&mut self, a: u32, b: u32) {
        self.next[a as usize] = b;
        self.prev[b as usize] = a;
    }

    /// A new vertex at `p` with rank `rank` (freed by a killed vertex), filed under `reg`.
    fn add(&mut self, p: P64, rank: u32, reg: u32) -> u32 {
        let v = self.pos.len() as u32;
        self.pos.push(p);
        self.next.push(NONE);
        self.prev.push(NONE);
        self.alive.push(true);
        self.rank.push(rank);
        self.at_rank[rank as usize] = v;
        self.reg.push(reg);
        self.owner[reg as usize] = v;
        self.live += 1;
        v
    }

    /// Gives `v`'s segment the filing `reg` (that of a killed vertex, whose segment covers it).
    fn refile(&mut self, v: u32, reg: u32) {
        let old = self.reg[v as usize];
        if self.owner[old as usize] == v {
            self.owner[old as usize] = NONE;
        }
        self.reg[v as usize] = reg;
        self.owner[reg as usize] = v;
    }

    /// Splits at the crossing `x` of segments `i` and `j` (`j` later) and keeps the longer
    /// piece, starting at `x`, with the plain algorithm's deduplication of repeated points.
    fn cut(&mut self, i: u32, j: u32, x: P64) {
        let (pi1, pj1) = (self.next[i as usize], self.next[j as usize]);
        let (seg_i, seg_j) = (self.seg_len(i), self.seg_len(j));
        // Piece A: x -> pi1 .. j -> x; piece B: x -> pj1 .. i -> x. Walk both in lockstep and
        // sum the one with fewer vertices, in the plain algorithm's order (so bit for bit its
        // length); the other is the rest of the ring, walked too only when the two are within
        // rounding of a tie.
        let (pi, pj) = (self.pos[i as usize], self.pos[j as usize]);
        let (ppi1, ppj1) = (self.pos[pi1 as usize], self.pos[pj1 as usize]);
        let (mut ca, mut cb) = (pi1, pj1);
        let (mut sa, mut sb) = (hyp(x, ppi1), hyp(x, ppj1));
        let (mut inner_a, mut inner_b) = (0.0f64, 0.0f64);
        let a_walked = loop {
            if ca == j {
                break true;
            }
            if cb == i {
                break false;
            }
            let (la, lb) = (self.seg_len(ca), self.seg_len(cb));
            (sa, inner_a) = (sa + la, inner_a + la);
            (sb, inner_b) = (sb + lb, inner_b + lb);
            ca = self.next[ca as usize];
            cb = self.next[cb as usize];
        };
        let (mut len_a, mut len_b) = if a_walked {
            let rest = self.total - seg_i - seg_j - inner_a;
            (sa + hyp(pj, x), hyp(x, ppj1) + rest + hyp(pi, x))
        } else {
            let rest = self.total - seg_i - seg_j - inner_b;
            (hyp(x, ppi1) + rest + hyp(pj, x), sb + hyp(pi, x))
        };
        if (len_a - len_b).abs() <= NEAR_TIE_REL * (len_a + len_b) {
            len_a = self.piece_len(x, pi1, j);
            len_b = self.piece_len(x, pj1, i);
        }
        let mut touched = Vec::with_capacity(3);
        if len_a > len_b {
            // Keep x, pi1 ..= j.
            let (rank_i, reg_i) = (self.rank[i as usize], self.reg[i as usize]);
            self.kill_run(pj1, i);
            self.total = len_a;
            match (x == ppi1, x == pj) {
                (true, true) => {
                    let jp = self.prev[j as usize];
                    self.kill(j);
                    self.link(jp, pi1);
                    self.head = pi1;
                    touched.extend([jp, pi1]);
                }
                (true, false) => {
                    self.link(j, pi1);
                    self.head = pi1;
                    touched.push(j);
                }
                (false, true) => {
                    self.refile(j, reg_i);
                    self.link(j, pi1);
                    self.head = j;
                    touched.push(j);
                }
                (false, false) => {
                    let v = self.add(x, rank_i, reg_i);
                    self.link(j, v);
                    self.link(v, pi1);
                    self.head = v;
                    touched.extend([j, v]);
                }
            }
        } else {
            // Keep x, pj1 .. i.
            let (rank_i1, reg_j) = (self.rank[pi1 as usize], self.reg[j as usize]);
            self.kill_run(pi1, j);
            self.total = len_b;
            match (x == ppj1, x == pi) {
                (true, true) => {
                    let ip = self.prev[i as usize];
                    self.kill(i);
                    self.link(ip, pj1);
                    self.head = pj1;
                    touched.extend([ip, pj1]);
                }
                (true, false) => {
                    self.link(i, pj1);
                    self.head = pj1;
                    touched.push(i);
                }
                (false, true) => {
                    self.refile(i, reg_j);
                    self.link(i, pj1);
                    self.head = i;
                    touched.push(i);
                }
                (false, false) => {
                    let v = self.add(x, rank_i1, reg_j);
                    self.link(i, v);
                    self.link(v, pj1);
                    self.head = v;
                    touched.extend([i, v]);
                }
            }
        }
        for &v in &touched {
            if self.alive[v as usize] {
                self.refile_if_uncovered(v);
            }
        }
        if self.live >= 4 {
            for v in touched {
                if self.alive[v as usize] {
                    self.touch(v);
                }
            }
        }
    }

    /// Length of the closed piece x -> from .. to -> x, summed in the plain algorithm's order.
    fn piece_len(&self, x: P64, from: u32, to: u32) -> f64 {
        let mut sum = hyp(x, self.pos[from as usize]);
        let mut v = from;
        while v != to {
            sum += self.seg_len(v);
            v = self.next[v as usize];
        }
        sum + hyp(self.pos[to as usize], x)
    }

    /// The first unchecked vertex along the ring from the head.
    fn first_dirty(&self) -> Option<u32> {
        let h = self.rank[self.head as usize];
        let r = self
            .dirty
            .range(h..)
            .next()
            .or_else(|| self.dirty.range(..h).next())?;
        Some(self.at_rank[*r as usize])
    }

    fn points(&self) -> Vec<P64> {
        let mut out = Vec::with_capacity(self.live);
        let mut v = self.head;
        for _ in 0..self.live {
            out.push(self.pos[v as usize]);
            v = self.next[v as usize];
        }
        out
    }
}

/// Cuts every loop out of the closed polyline `pts` until no two non-adjacent segments
/// cross: at the first crossing along the ring (segment `i` in order from the start, the
/// crossing nearest its start), the curve splits into two closed pieces joined at the
/// crossing point; the longer piece (the outer envelope of a fold) is kept, starting at the
/// crossing point. Repeated points are dropped. O(n log n) for n points (see the module doc).
pub fn remove_loops(mut pts: Vec<P64>) -> Vec<P64> {
    pts.dedup();
    while pts.len() > 1 && pts[0] == pts[pts.len() - 1] {
        pts.pop();
    }
    if pts.len() < 4 || pts.len() >= NONE as usize {
        return pts;
    }
    let mut ring = Ring::new(&pts);
    while ring.live >= 4 {
        let Some(v) = ring.first_dirty() else {
            break;
        };
        match ring.first_crossing(v) {
            Some((w, x)) => ring.cut(v, w, x),
            None => {
                let r = ring.rank[v as usize];
                ring.dirty.remove(&r);
            }
        }
    }
    ring.points()
}
