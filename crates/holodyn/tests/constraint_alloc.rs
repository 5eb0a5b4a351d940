//! Zero heap allocations in the constraint-space evaluation after
//! construction. A counting global allocator wraps the system one; this file
//! holds one test per counted path so no other test thread allocates while a
//! window is open (tests in one binary run in parallel).
//!
//! The constraint-space regressor Ȳ_c (`update_regressor`) is counted in its
//! own test.

use std::sync::Arc;

use holodyn::constraint::{
    ConstraintSpace, Cylinder, Edge, IkOptions, PlanarCircle, PlanarLine, Plane, Sphere, Surface,
};
use holodyn::robots::{planar, puma560, PlanarLink};
use holodyn::{Data, Model, TaskSpace};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::*;

fn setups() -> Vec<(Model, Arc<dyn Surface>, Vec<f64>)> {
    let puma = puma560();
    let q = vec![0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
    let mut data = Data::new(&puma);
    holodyn::kinematics::forward_kinematics(&puma, &mut data, &q).unwrap();
    let e = data.ee.pos;
    let spatial: Vec<Arc<dyn Surface>> = vec![
        Arc::new(Plane::new([e.x, e.y, e.z - 0.03], [0.0, 0.3, 1.0]).unwrap()),
        Arc::new(Sphere::new([e.x + 0.264, e.y + 0.198, e.z], 0.3).unwrap()),
        Arc::new(Cylinder::new([e.x + 0.14, e.y - 0.18, e.z], [0.1, 0.0, 1.0], 0.2).unwrap()),
        Arc::new(Edge::orthogonal([e.x, e.y, e.z + 0.02], [1.0, 1.0, 0.2], [0.0, 0.0, 1.0]).unwrap()),
    ];
    let mut out: Vec<_> = spatial.into_iter().map(|s| (puma.clone(), s, q.clone())).collect();
    let p2 = planar(&[PlanarLink::rod(1.0, 2.0), PlanarLink::rod(0.8, 1.5)], None).unwrap();
    let p3 = planar(
        &[
            PlanarLink::rod(0.8, 2.0),
            PlanarLink::rod(0.6, 1.5),
            PlanarLink::rod(0.4, 1.0),
        ],
        None,
    )
    .unwrap();
    for (m, q, t) in [
        (p2, vec![0.4, 1.1], TaskSpace::PlanarXY),
        (p3, vec![0.3, 0.9, -0.6], TaskSpace::PlanarXYPhi),
    ] {
        let line: Arc<dyn Surface> = Arc::new(PlanarLine::new([2.0, 2.0], [0.3, 1.0], t).unwrap());
        let circle: Arc<dyn Surface> = Arc::new(PlanarCircle::new([3.0, 0.0], 0.3, t).unwrap());
        out.push((m.clone(), line, q.clone()));
        out.push((m, circle, q));
    }
    // start every case on its surface
    out.into_iter()
        .map(|(m, s, q)| {
            let q = holodyn::constraint::project_onto_surface(&m, s.clone(), &q, IkOptions::default())
                .map(|sol| sol.q)
                .unwrap_or(q);
            (m, s, q)
        })
        .collect()
}

#[test]
fn update_and_maps_do_not_allocate() {
    // hold the window for the whole test: the other test's setup must not allocate while we count
    let _guard = window();
    let cases = setups();
    for (model, surface, q) in &cases {
        let n = model.n();
        let mut cs = ConstraintSpace::new(model, surface.clone()).unwrap();
        let mut data = Data::new(model);
        let qd = vec![0.3; n];
        let xd_r = vec![0.1; n];
        let xdd_r = vec![-0.2; n];
        let tau = vec![1.5; n];
        let (mut f, mut t, mut v, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        cs.update(model, &mut data, q, &qd).unwrap(); // warm-up
        let (res, allocs) = count(|| {
            cs.update_kinematics(model, &mut data, q)?;
            cs.update(model, &mut data, q, &qd)?;
            cs.force_from_torque(&tau, &mut f)?;
            cs.torque_from_force(&f, &mut t)?;
            cs.joint_velocity(&xd_r, &mut v)?;
            cs.reference_force(&xd_r, &xdd_r, &mut r)
        });
        res.unwrap();
        assert_eq!(allocs, 0, "{} on {}: {allocs} allocations", model.name, surface.name());
    }
}

#[test]
fn regressor_does_not_allocate() {
    // hold the window for the whole test: the other test's setup must not allocate while we count
    let _guard = window();
    let cases = setups();
    for (model, surface, q) in &cases {
        let n = model.n();
        let mut cs = ConstraintSpace::new(model, surface.clone()).unwrap();
        let mut data = Data::new(model);
        let (qd, xd_r, xdd_r) = (vec![0.3; n], vec![0.1; n], vec![-0.2; n]);
        cs.update(model, &mut data, q, &qd).unwrap();
        cs.update_regressor(model, &mut data, &xd_r, &xdd_r).unwrap();
        let (res, allocs) = count(|| cs.update_regressor(model, &mut data, &xd_r, &xdd_r));
        res.unwrap();
        assert_eq!(allocs, 0, "{} on {}: {allocs} allocations", model.name, surface.name());
    }
}
