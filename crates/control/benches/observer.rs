//! Cost of one observer update and of one full joint-law step, per joint.
//! Run: `cargo bench -p tddob-control --bench observer`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use tddob_control::{
    AccelerationSource, Compensation, Discretisation, JointLaw, JointSample, Observer, PdGains,
    QFilter, Reference,
};

const PERIOD: f64 = 0.001;

fn sources() -> [(&'static str, AccelerationSource, QFilter); 4] {
    let low_pass = QFilter::LowPass {
        order: 2,
        bandwidth: 100.0,
        discretisation: Discretisation::Exact,
    };
    [
        (
            "td-delayed",
            AccelerationSource::DelayedAcceleration,
            QFilter::Identity,
        ),
        (
            "td-direct",
            AccelerationSource::MeasuredAcceleration,
            QFilter::Identity,
        ),
        (
            "td-delayed+Q2",
            AccelerationSource::DelayedAcceleration,
            low_pass,
        ),
        (
            "inverse-model+Q2",
            AccelerationSource::FilteredVelocity,
            low_pass,
        ),
    ]
}

fn observer_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("observer_update");
    for (name, acceleration, q_filter) in sources() {
        let model = Observer {
            nominal_inertia: 1.5,
            q_filter,
            acceleration,
        }
        .discretise(PERIOD)
        .expect("valid observer");
        let mut sample = JointSample::default();
        let mut state = model.initial_state(&sample);
        let mut k = 0u32;
        group.bench_function(name, |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                sample.velocity = f64::from(k % 100) * 1e-3;
                black_box(model.update(&mut state, black_box(0.3), black_box(&sample)))
            })
        });
    }
    group.finish();
}

fn joint_law_step(c: &mut Criterion) {
    let law = JointLaw {
        gains: PdGains {
            kp: 100.0,
            kd: 20.0,
        },
        nominal_inertia: 1.5,
        torque_limit: 87.0,
        compensation: Compensation::Observer {
            q_filter: QFilter::Identity,
            acceleration: AccelerationSource::DelayedAcceleration,
        },
        switch_on_time: 0.0,
        switch_on_ramp: 0.0,
        wraps_position: false,
    }
    .discretise(PERIOD)
    .expect("valid law");
    let mut sample = JointSample::default();
    let mut state = law.initial_state(&sample);
    let reference = Reference {
        position: 1.0,
        velocity: 0.0,
        acceleration: 0.0,
    };
    let mut k = 0u32;
    c.bench_function("joint_law_step/td-delayed", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            sample.velocity = f64::from(k % 100) * 1e-3;
            black_box(law.step(&mut state, 1.0, &reference, black_box(&sample), 0.0))
        })
    });
}

criterion_group!(benches, observer_update, joint_law_step);
criterion_main!(benches);
