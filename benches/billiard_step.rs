//! The billiard physics step with 16 balls: `cargo bench --bench billiard_step`.
//!
//! Each sample plays the first second (1000 steps) of the break of `scenes/shots/break.json`
//! (the full rack of 16 balls, the busiest part of a game: the rack scatters, balls meet each
//! other and the cushions), from the strike; criterion reports the time of those 1000 steps,
//! so the time per step is the figure / 1000. A second bench steps 16 resting balls.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use turboray::billiard::{Room, Script, Simulation};

fn break_shot() -> (Script, &'static Room) {
    let room = Room::standard();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/shots/break.json");
    (Script::load(&path, room).expect("the break script"), room)
}

fn physics(c: &mut Criterion) {
    let (script, room) = break_shot();
    let mut group = c.benchmark_group("billiard");
    group.sample_size(20);
    group.bench_function("break: 1000 steps of 16 balls", |b| {
        b.iter_batched(
            || {
                let mut simulation = Simulation::new(room, &script.layout).unwrap();
                simulation.strike(script.strikes[0].strike).unwrap();
                simulation
            },
            |mut simulation| {
                for _ in 0..1000 {
                    simulation.step();
                }
                black_box(simulation.balls()[0].position)
            },
            BatchSize::LargeInput,
        );
    });
    group.bench_function("at rest: 1000 steps of 16 balls", |b| {
        b.iter_batched(
            || Simulation::new(room, &script.layout).unwrap(),
            |mut simulation| {
                for _ in 0..1000 {
                    simulation.step();
                }
                black_box(simulation.balls()[0].position)
            },
            BatchSize::LargeInput,
        );
    });
    group.finish();
}

criterion_group!(benches, physics);
criterion_main!(benches);
