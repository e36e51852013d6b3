//! Criterion benches of the exact redesign at scale, per phase of the one pipeline
//! (ideal_loop, rows, subspace, reduce, qp, check) and end to end, on planar truss towers as lumped
//! models (the same construction as `pamix.scaling.truss_problem`: one spring and one damper
//! per bar, one mass per DOF, 3 point actuators at the top, H = I, u = −0.5 (q + q') at the
//! actuated coordinates, lower bounds at half the current values, 0.9 m on masses).
//!
//! Each phase is timed with `iter_custom` from the phase timings the solver reports, so the
//! numbers are the phases inside one real solve.
//!
//!     cargo bench -p pamix-bench --bench scale_phases

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode};
use faer::Mat;
use pamix::assembly::Linking;
use pamix::redesign::{redesign, Options, Problem};
use pamix::structure::{term_sum, Kind, Terms};
use std::time::Duration;

pub struct Truss {
    pub terms: Terms,
    pub kinds: Vec<Kind>,
    pub s: Vec<f64>,
    pub b: Mat<f64>,
    pub g: Mat<f64>,
    pub lower: Vec<f64>,
}

/// Planar truss tower, `bays` × `stories`, x-braced, fixed base (see pamix.generators).
pub fn truss(bays: usize, stories: usize, zeta: f64) -> Truss {
    let nid = |i: usize, j: usize| j * (bays + 1) + i;
    let node = |n: usize| ((n % (bays + 1)) as f64, (n / (bays + 1)) as f64);
    let mut members = Vec::new();
    for j in 1..=stories {
        for i in 0..=bays {
            members.push((nid(i, j - 1), nid(i, j)));
        }
        for i in 0..bays {
            members.push((nid(i, j), nid(i + 1, j)));
        }
        for i in 0..bays {
            members.push((nid(i, j - 1), nid(i + 1, j)));
            members.push((nid(i + 1, j - 1), nid(i, j)));
        }
    }
    let nn = (bays + 1) * (stories + 1);
    let free = |n: usize| if n > bays { Some(n - (bays + 1)) } else { None };
    let nq = 2 * (nn - (bays + 1));
    let nm = members.len();
    let mut bk = Mat::<f64>::zeros(nq, nm);
    let mut k = vec![0.0; nm];
    let mut mnode = vec![0.0; nn];
    for (e, &(a, b)) in members.iter().enumerate() {
        let (pa, pb) = (node(a), node(b));
        let (dx, dy) = (pb.0 - pa.0, pb.1 - pa.1);
        let l = (dx * dx + dy * dy).sqrt();
        for (n, sg) in [(a, 1.0), (b, -1.0)] {
            if let Some(c) = free(n) {
                bk[(2 * c, e)] = sg * dx / l;
                bk[(2 * c + 1, e)] = sg * dy / l;
            }
        }
        k[e] = 1.0 / l;
        mnode[a] += l / 2.0;
        mnode[b] += l / 2.0;
    }
    let m: Vec<f64> = (bays + 1..nn).flat_map(|n| [mnode[n], mnode[n]]).collect();
    let w0 = ((k.iter().sum::<f64>() / nm as f64) / (m.iter().sum::<f64>() / nq as f64)).sqrt();
    let d: Vec<f64> = k.iter().map(|v| 2.0 * zeta * v / w0).collect();
    let nt = 2 * nm + nq;
    let terms = Mat::from_fn(nq, nt, |i, t| {
        if t < nm {
            bk[(i, t)]
        } else if t < 2 * nm {
            bk[(i, t - nm)]
        } else if i == t - 2 * nm {
            1.0
        } else {
            0.0
        }
    });
    let kinds: Vec<Kind> = (0..nt)
        .map(|t| {
            if t < nm {
                Kind::Stiffness
            } else if t < 2 * nm {
                Kind::Damping
            } else {
                Kind::Mass
            }
        })
        .collect();
    let s: Vec<f64> = k.iter().chain(d.iter()).chain(m.iter()).copied().collect();
    let top: Vec<usize> = (0..=bays).map(|i| free(nid(i, stories)).unwrap()).collect();
    let act: Vec<usize> = top
        .iter()
        .map(|c| 2 * c)
        .chain(top.iter().map(|c| 2 * c + 1))
        .take(3)
        .collect();
    let b = Mat::from_fn(nq, act.len(), |i, j| if act[j] == i { 1.0 } else { 0.0 });
    let g = Mat::from_fn(act.len(), 2 * nq, |u, j| {
        if j == act[u] || j == nq + act[u] {
            -0.5
        } else {
            0.0
        }
    });
    let lower = s
        .iter()
        .zip(&kinds)
        .map(|(v, &kd)| if kd == Kind::Mass { 0.9 * v } else { 0.5 * v })
        .collect();
    Truss {
        terms: Terms::from_dense(terms.as_ref()),
        kinds,
        s,
        b,
        g,
        lower,
    }
}

fn bench(c: &mut Criterion) {
    let mut grp = c.benchmark_group("scale_phases");
    // Each iteration is a whole solve of which one phase is measured (`iter_custom`), so use
    // flat sampling with a tiny time target: criterion then runs one solve per sample.
    grp.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_millis(10));
    for &(bays, stories, all) in &[(3usize, 5usize, true), (6, 12, true), (10, 20, false)] {
        let t = truss(bays, stories, 0.005);
        let n = 2 * t.terms.nrows();
        let m = term_sum(&t.terms, &t.kinds, &t.s, Kind::Mass);
        let d = term_sum(&t.terms, &t.kinds, &t.s, Kind::Damping);
        let k = term_sum(&t.terms, &t.kinds, &t.s, Kind::Stiffness);
        let nt = t.s.len();
        let p = Problem {
            m: m.as_ref(),
            d: d.as_ref(),
            k: k.as_ref(),
            b: t.b.as_ref(),
            h: None,
            g: t.g.as_ref(),
            terms: &t.terms,
            kinds: t.kinds.clone(),
            link: Linking::identity(nt),
            s: t.s.clone(),
            lower: t.lower.clone(),
            upper: vec![f64::INFINITY; nt],
            r: None,
            x0: None,
            names: None,
            controller: None,
        };
        let o = Options::default();
        let phases: &[&str] = if all {
            &[
                "ideal_loop",
                "rows",
                "subspace",
                "reduce",
                "qp",
                "check",
                "total",
            ]
        } else {
            &["total"]
        };
        for &phase in phases {
            grp.bench_with_input(BenchmarkId::new(phase, n), &n, |bch, _| {
                bch.iter_custom(|iters| {
                    let mut tot = Duration::ZERO;
                    for _ in 0..iters {
                        let out = redesign(&p, &o).expect("redesign");
                        let secs: f64 = out
                            .timings
                            .iter()
                            .filter(|(k, _)| phase == "total" || *k == phase)
                            .map(|x| x.1)
                            .sum();
                        tot += Duration::from_secs_f64(secs);
                    }
                    tot
                })
            });
        }
    }
    grp.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
