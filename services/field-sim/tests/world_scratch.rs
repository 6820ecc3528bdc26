use std::time::Instant;
use field_sim::opponents::OpponentKind;
use field_sim::physics::*;
use field_sim::rng::Rng;
use field_sim::world::*;
use shared_types::*;
#[test]
fn scratch() {
    let mut p = Physics::new(FieldGeometry::FIVE_A_SIDE, PhysicsParams::default(), 5, &mut Rng::new(1));
    for (k, team) in [Team::Us, Team::Them].into_iter().enumerate() { for i in 0..5 { p.place_robot(team, i, -800.0 + 400.0*i as f64, -400.0 + 800.0*k as f64, 0.3); } }
    let refs = [[300.0f32, 310.0]; 5];
    let n = 100_000;
    let t = Instant::now();
    for _ in 0..n { p.step(0.001, &refs, &refs); }
    eprintln!("physics: {:.2} us", t.elapsed().as_secs_f64()*1e6/n as f64);
    let mut w = World::new(WorldConfig::new(5, OpponentKind::Basic, 1)).unwrap();
    w.set_team_ready(true);
    let t = Instant::now();
    for _ in 0..n { w.step(0.001, &[[0.0;2];5]); }
    eprintln!("world basic idle: {:.2} us  phase {:?}", t.elapsed().as_secs_f64()*1e6/n as f64, w.phase());
    let t = Instant::now();
    let mut s = 0.0;
    for _ in 0..n { s += w.truth().ball.x_mm; }
    eprintln!("truth: {:.3} us {s}", t.elapsed().as_secs_f64()*1e6/n as f64);
    let mut w = World::new(WorldConfig::new(5, OpponentKind::Still, 1)).unwrap();
    w.set_team_ready(true);
    let t = Instant::now();
    for _ in 0..n { w.step(0.001, &[[0.0;2];5]); }
    eprintln!("world still idle: {:.2} us", t.elapsed().as_secs_f64()*1e6/n as f64);
}
