//! Cost of one IMU sample of a full run: truth + INS mechanization + error sources.
//! `cargo bench -p inscoast-benches --bench step`. `single/*`: one run, one sample per iteration
//! (what the FMU does); `batch/<path>/*`: one batch of runs in the SIMD lanes of each path
//! this CPU has (4 lanes SSE2, 8 lanes AVX2, 16 lanes AVX-512), reported per run-sample;
//! `draws/<path>/twelve_normals`: only the twelve standard normal draws a run-sample of the
//! study's sources makes (three per white-noise and Gauss–Markov source), in the same lanes,
//! reported per run-sample: the generator's share of `batch/*/all_study_sources`;
//! `draws/<path>/twelve_first_attempts` (AVX2, AVX-512): the vector kernel's first attempts
//! of those draws alone, without redrawing the lanes that reject (the generator's floor).
//! `hypot/<path>/{libm,inscoast}`: one scalar `hypot` per lane after a vector operation on the
//! lanes, as the campaign takes each run's horizontal error, inside the path's kernel: libm's
//! (an inline-assembly `sqrtsd`) against `inscoast::math::hypot` (the same bits), per call.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use inscoast::RunBatch;
use inscoast::Source;
use inscoast::rng::{LaneStreams, Normals3, Streams, stream_key, ziggurat_edges};
use inscoast::simd::{
    Kernel, LaneArray, LaneCount, Lanes, SimdPath, SupportedLanes, VerifiedPath, dispatch,
    ziggurat_first_k,
};
use inscoast::{ModelConfig, Parameters, Run, SourceSet};
use std::hint::black_box;
use std::sync::Arc;

/// Steps one batch `samples` times on a path.
struct Steps<'a> {
    cfg: &'a Arc<ModelConfig>,
    samples: u64,
}

impl Kernel for Steps<'_> {
    type Output = f64;
    #[inline(always)]
    fn run<const N: usize>(self) -> f64
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let mut b = RunBatch::<N>::new(self.cfg.clone(), std::array::from_fn(|i| i as u64));
        b.step_n(self.samples);
        black_box(b.positions())[0][0]
    }
}

/// The sources that draw three normals a sample in the study.
const DRAWN: [Source; 4] = [
    Source::GyroWhite,
    Source::GyroGaussMarkov,
    Source::AccelWhite,
    Source::AccelGaussMarkov,
];

/// The twelve draws of `samples` run-samples in one batch of lanes on a path.
struct Draws {
    samples: u64,
}

impl Kernel for Draws {
    type Output = f64;
    #[inline(always)]
    fn run<const N: usize>(self) -> f64
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let streams: [Streams; N] = std::array::from_fn(|i| Streams::new(1, i as u64));
        let mut lanes = LaneStreams::<N>::from_runs(&streams);
        let mut acc = Lanes::<N>::from_array([0.0; N]);
        for _ in 0..self.samples {
            for s in DRAWN {
                let v = lanes.normals3(s);
                acc += v.x + v.y + v.z;
            }
        }
        black_box(acc).to_array()[0]
    }
}

/// Only the vector kernel's first attempts of the same twelve draws (four calls of three),
/// rejected lanes left as they are: the generator's cost without its rejection path.
struct FirstAttempts {
    samples: u64,
}

impl Kernel for FirstAttempts {
    type Output = f64;
    #[inline(always)]
    fn run<const N: usize>(self) -> f64
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let path = VerifiedPath::current();
        let edges = ziggurat_edges();
        let mut counters: [[u64; N]; 4] =
            std::array::from_fn(|s| std::array::from_fn(|l| stream_key(1, l as u64, DRAWN[s])));
        let mut z = [[0.0; N]; 3];
        let mut acc = Lanes::<N>::from_array([0.0; N]);
        let mut rejected = 0u32;
        for _ in 0..self.samples {
            for c in &mut counters {
                let Some(r) = ziggurat_first_k::<N, 3>(path, c, edges, &mut z) else {
                    return f64::NAN;
                };
                rejected |= r[0] | r[1] | r[2];
                acc += Lanes::<N>::from_array(z[0])
                    + Lanes::<N>::from_array(z[1])
                    + Lanes::<N>::from_array(z[2]);
            }
        }
        black_box(rejected);
        black_box(acc).to_array()[0]
    }
}

/// `samples` rounds of a vector update of the lanes followed by one scalar `hypot` per lane,
/// libm's (`LIBM`) or the library's, called directly so that it is inlined into the kernel as
/// in the campaign (through a function pointer the call would be out of line, after a
/// `vzeroupper`, and pay no penalty).
struct Hypots<const LIBM: bool> {
    samples: u64,
}

impl<const LIBM: bool> Kernel for Hypots<LIBM> {
    type Output = f64;
    #[inline(always)]
    fn run<const N: usize>(self) -> f64
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let mut x = Lanes::<N>::from_array(std::array::from_fn(|i| 1.0 + i as f64));
        let step = Lanes::<N>::from_array([1.000_000_1; N]);
        let mut acc = 0.0;
        for _ in 0..self.samples {
            x = black_box(x * step);
            let a = x.to_array();
            for v in a {
                acc += if LIBM {
                    libm::hypot(v, 0.5 * v)
                } else {
                    inscoast::math::hypot(v, 0.5 * v)
                };
            }
        }
        acc
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("imu_sample");
    let study = Parameters::default();
    let turn = Parameters {
        truth_trajectory: 1,
        ..Default::default()
    };
    let cases = [
        ("stationary/all_study_sources", &study, SourceSet::ALL),
        ("stationary/no_sources", &study, SourceSet::NONE),
        ("turn/all_study_sources", &turn, SourceSet::ALL),
    ];
    // Samples per batch iteration: long enough that building the batch is negligible.
    const SAMPLES: u64 = 2000;
    for (name, p, set) in cases {
        let cfg = Arc::new(ModelConfig::with_options(p, set, Default::default()).expect("valid"));
        let mut run = Run::new(cfg.clone(), 0);
        g.throughput(Throughput::Elements(1));
        g.bench_function(format!("single/{name}"), |b| {
            b.iter(|| {
                run.step();
                black_box(&run);
            })
        });
        for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
            g.throughput(Throughput::Elements(SAMPLES * path.lanes() as u64));
            g.bench_function(format!("batch/{path}/{name}"), |b| {
                b.iter(|| {
                    dispatch(
                        path,
                        Steps {
                            cfg: &cfg,
                            samples: SAMPLES,
                        },
                    )
                })
            });
        }
    }
    for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
        g.throughput(Throughput::Elements(SAMPLES * path.lanes() as u64));
        g.bench_function(format!("hypot/{path}/libm"), |b| {
            b.iter(|| dispatch(path, Hypots::<true> { samples: SAMPLES }))
        });
        g.bench_function(format!("hypot/{path}/inscoast"), |b| {
            b.iter(|| dispatch(path, Hypots::<false> { samples: SAMPLES }))
        });
        g.bench_function(format!("draws/{path}/twelve_normals"), |b| {
            b.iter(|| dispatch(path, Draws { samples: SAMPLES }))
        });
        if path != SimdPath::Sse2 {
            g.bench_function(format!("draws/{path}/twelve_first_attempts"), |b| {
                b.iter(|| dispatch(path, FirstAttempts { samples: SAMPLES }))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
