//! Contacts between the floor (a half-space) and a capsule, on their own
//! path: the same points, normals and matched impulses as parry's general
//! half-space generator, without its dynamic dispatch and without
//! reallocating the manifold's points every step.
//!
//! Twelve of the Ant's thirteen colliders are capsules, and the floor meets
//! each one that comes near it (patch 0011 bounds the floor's AABB by its
//! plane; before, it met all of them every step). Parry's
//! [`DefaultQueryDispatcher`] reaches the closed form through about nine
//! indirect calls and moves the old points out of the manifold (one
//! allocation per touching pair); [`FloorFirst`] answers (half-space,
//! capsule) pairs itself, in the same arithmetic, and hands every other
//! query on. `World` installs it with [`FloorFirst::dispatcher`].

use rapier3d::parry::math::{Pose, Real, Vector};
use rapier3d::parry::query::details::{ContactManifoldsWorkspace, NormalConstraints};
use rapier3d::parry::query::{
    ClosestPoints, Contact, ContactManifold, DefaultQueryDispatcher, NonlinearRigidMotion,
    PersistentQueryDispatcher, QueryDispatcher, QueryDispatcherChain, ShapeCastHit,
    ShapeCastOptions, ShapeDistance, ShapeIntersection, TrackedContact, Unsupported,
};
use rapier3d::parry::shape::{
    Capsule, HalfSpace, PackedFeatureId, PolygonalFeature, PolygonalFeatureMap, Shape,
};

/// Answers (half-space, capsule) contact manifolds; `Unsupported` for the
/// rest, which the chained default dispatcher answers.
#[derive(Clone, Copy, Debug, Default)]
pub struct FloorFirst;

impl FloorFirst {
    /// This dispatcher, then parry's default for everything else.
    pub fn dispatcher() -> QueryDispatcherChain<FloorFirst, DefaultQueryDispatcher> {
        FloorFirst.chain(DefaultQueryDispatcher)
    }
}

/// The most points a half-space–capsule manifold holds (the segment's two
/// ends).
const MAX_POINTS: usize = 2;

/// The manifold of `halfspace` (shape 1) and `capsule` (shape 2, at `pos12`
/// in the half-space's frame), as parry's `contact_manifold_halfspace_pfm`
/// writes it, operation for operation, keeping the points' storage.
fn halfspace_capsule<M, C: Default + Copy>(
    pos12: &Pose,
    halfspace: &HalfSpace,
    capsule: &Capsule,
    prediction: Real,
    manifold: &mut ContactManifold<M, C>,
) -> Result<(), Unsupported> {
    if manifold.points.len() > MAX_POINTS {
        return Err(Unsupported); // not one of ours: let parry handle it
    }
    let mut old = [TrackedContact::<C>::new(
        Vector::ZERO,
        Vector::ZERO,
        PackedFeatureId::UNKNOWN,
        PackedFeatureId::UNKNOWN,
        0.0,
    ); MAX_POINTS];
    let old = &mut old[..manifold.points.len()];
    old.copy_from_slice(&manifold.points);
    manifold.points.clear();

    let normal1_2 = pos12.rotation.inverse() * halfspace.normal;
    let mut feature = PolygonalFeature::default();
    capsule
        .segment
        .local_support_feature(-normal1_2, &mut feature);
    let radius = capsule.radius;
    for i in 0..feature.num_vertices {
        let vtx2 = feature.vertices[i];
        let vtx2_1 = pos12 * vtx2;
        let dist_to_plane = vtx2_1.dot(halfspace.normal);
        if dist_to_plane - radius <= prediction {
            manifold.points.push(TrackedContact::flipped(
                vtx2_1 - halfspace.normal * dist_to_plane,
                vtx2 - normal1_2 * radius,
                PackedFeatureId::face(0),
                feature.vids[i],
                dist_to_plane - radius,
                false,
            ));
        }
    }
    manifold.local_n1 = halfspace.normal;
    manifold.local_n2 = -normal1_2;
    manifold.match_contacts(old);
    Ok(())
}

impl QueryDispatcher for FloorFirst {
    fn intersection_test(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        Err(Unsupported)
    }

    fn distance(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        Err(Unsupported)
    }

    fn contact(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        Err(Unsupported)
    }

    fn closest_points(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes(
        &self,
        _: &Pose,
        _: Vector,
        _: &dyn Shape,
        _: &dyn Shape,
        _: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes_nonlinear(
        &self,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: Real,
        _: Real,
        _: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }
}

impl<M, C> PersistentQueryDispatcher<M, C> for FloorFirst
where
    M: Default + Clone + Send + Sync,
    C: Default + Copy + Send + Sync,
{
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
        manifolds: &mut Vec<ContactManifold<M, C>>,
        _: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        let (Some(halfspace), Some(capsule)) = (g1.as_halfspace(), g2.as_capsule()) else {
            return Err(Unsupported);
        };
        // As the default dispatcher: one manifold for two convex shapes.
        if manifolds.is_empty() {
            manifolds.push(ContactManifold::new());
        }
        halfspace_capsule(pos12, halfspace, capsule, prediction, &mut manifolds[0])
    }

    fn contact_manifold_convex_convex(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Option<&dyn NormalConstraints>,
        _: Option<&dyn NormalConstraints>,
        _: Real,
        _: &mut ContactManifold<M, C>,
    ) -> Result<(), Unsupported> {
        Err(Unsupported)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
    use rapier3d::parry::math::Rotation;

    type Manifold = ContactManifold<(), f32>;

    /// Runs `dispatcher` over a sequence of poses of a capsule above,
    /// on and through the floor, each step from the previous manifold (as
    /// a persistent pair does), with the previous step's contacts tagged
    /// by their data so that matching shows.
    fn manifolds(dispatcher: &dyn PersistentQueryDispatcher<(), f32>) -> Vec<Manifold> {
        let floor = HalfSpace::new(Vector::Z);
        let capsule = Capsule::new(
            Vector::new(-0.2, 0.1, 0.0),
            Vector::new(0.2, -0.1, 0.05),
            0.08,
        );
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let mut manifolds: Vec<Manifold> = Vec::new();
        let mut out = Vec::new();
        for k in 0..400 {
            let pose = Pose::from_parts(
                Vector::new(
                    rng.random_range(-1.0..1.0),
                    0.3,
                    rng.random_range(-0.15..0.3),
                ),
                Rotation::from_scaled_axis(Vector::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-3.0..3.0),
                )),
            );
            for (i, p) in manifolds
                .iter_mut()
                .flat_map(|m| m.points.iter_mut())
                .enumerate()
            {
                p.data = (k * 10 + i) as f32;
            }
            dispatcher
                .contact_manifolds(&pose, &floor, &capsule, 0.02, &mut manifolds, &mut None)
                .unwrap();
            out.push(manifolds[0].clone());
        }
        out
    }

    #[test]
    fn floor_capsule_manifolds_equal_parrys_bit_for_bit() {
        let ours = manifolds(&FloorFirst::dispatcher());
        let parrys = manifolds(&DefaultQueryDispatcher);
        let touching = ours.iter().filter(|m| !m.points.is_empty()).count();
        assert!(
            touching > 50 && touching < 350,
            "{touching} of 400 touching"
        );
        for (k, (a, b)) in ours.iter().zip(&parrys).enumerate() {
            assert_eq!(a.points.len(), b.points.len(), "step {k}");
            assert_eq!(
                (a.local_n1, a.local_n2),
                (b.local_n1, b.local_n2),
                "step {k}"
            );
            for (p, q) in a.points.iter().zip(&b.points) {
                assert_eq!(
                    (
                        p.local_p1,
                        p.local_p2,
                        p.fid1,
                        p.fid2,
                        p.dist.to_bits(),
                        p.data.to_bits()
                    ),
                    (
                        q.local_p1,
                        q.local_p2,
                        q.fid1,
                        q.fid2,
                        q.dist.to_bits(),
                        q.data.to_bits()
                    ),
                    "step {k}"
                );
            }
        }
        // Other pairs are not ours.
        let ball = rapier3d::parry::shape::Ball::new(0.1);
        let r = FloorFirst.contact_manifolds(
            &Pose::IDENTITY,
            &HalfSpace::new(Vector::Z),
            &ball,
            0.0,
            &mut Vec::<Manifold>::new(),
            &mut None,
        );
        assert!(r.is_err());
    }
}
