//! Ray queries over a scene's geometry, behind one trait.
//!
//! The integrator is generic over [`Accelerator`]; each backend answers the same two
//! queries with the same [`Hit`]s (same primitive ids, same barycentrics), so their results
//! can be compared ray by ray (see `turboray compare`).

pub mod apex_buffer;
pub mod backend;
#[cfg(any(feature = "embree", feature = "embree4"))]
#[allow(unsafe_code)]
pub mod embree;
pub mod kdtree;
pub mod list;
pub mod with_motion;

use arrayvec::ArrayVec;

use crate::error::sentence;
pub use crate::geometry::{Hit, PrimitiveId};
use crate::math::{Ray, Vec3};

/// The most rays [`Accelerator::intersect_packet`] and [`Accelerator::occluded_packet`] trace
/// together (as many as an AVX2 register holds `f32`s, and Embree's `rtcIntersect8`).
pub const PACKET_LANES: usize = 8;

/// The most rays one call of [`Accelerator::occluded_bundle_deferred`] takes.
pub const BUNDLE_RAYS: usize = 64;

/// Where the rays of a shadow bundle run, known before they are made
/// ([`Accelerator::occluded_bundle_deferred`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BundleShape {
    /// The first ray's origin.
    pub origin: Vec3,
    /// The largest distance from `origin` to another ray's origin, as
    /// `(ray.origin - origin).length()` computes it.
    pub spread: f32,
    /// How many rays the bundle has (at most [`BUNDLE_RAYS`]).
    pub rays: usize,
    /// The light's bounding ball (centre, radius), which holds every ray's target.
    pub light: (Vec3, f32),
}

/// Answers the two ray queries the integrator asks. Implementations must agree on every hit.
pub trait Accelerator: Send + Sync {
    /// Closest hit with t in (ray.t_min, ray.t_max), at ray.time.
    fn intersect(&self, ray: &Ray) -> Option<Hit>;
    /// Any hit with t in (ray.t_min, ray.t_max), at ray.time: for shadow rays.
    fn occluded(&self, ray: &Ray) -> bool;

    /// [`Accelerator::intersect`] for each ray of `rays`, into `hits[i]`: the same hits. A
    /// backend may trace them in packets of [`PACKET_LANES`] consecutive rays, which pays when
    /// a packet's rays are alike (camera rays of neighbouring pixels, shadow rays from
    /// neighbouring points toward one light); the default traces them one by one.
    ///
    /// # Panics
    /// When `hits` is shorter than `rays`.
    fn intersect_packet(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        for (ray, hit) in rays.iter().zip(&mut hits[..rays.len()]) {
            *hit = self.intersect(ray);
        }
    }

    /// [`Accelerator::occluded`] for each ray of `rays`, into `occluded[i]`, as
    /// [`Accelerator::intersect_packet`] is to [`Accelerator::intersect`].
    ///
    /// # Panics
    /// When `occluded` is shorter than `rays`.
    fn occluded_packet(&self, rays: &[Ray], occluded: &mut [bool]) {
        for (ray, out) in rays.iter().zip(&mut occluded[..rays.len()]) {
            *out = self.occluded(ray);
        }
    }

    /// [`Accelerator::occluded`] for a shadow ray toward the point light `light` (its index in
    /// the scene's lights), from [`crate::math::spawn_ray_to`]. A backend that keeps a
    /// structure for that light's rays ([`apex_buffer::ApexBuffer`]) may answer from it, with
    /// [`Accelerator::occluded_bundle`]'s licence: a hit on a triangle whose plane the ray's
    /// segment does not cross may be refused. The default asks [`Accelerator::occluded`].
    fn occluded_toward_light(&self, ray: &Ray, light: usize) -> bool {
        let _ = light;
        self.occluded(ray)
    }

    /// [`Accelerator::occluded`] for each ray of a shadow bundle, into `occluded[i]`. The
    /// rays are those of one bundle toward a light: every ray's segment, from
    /// `origin + t_min·direction` to `origin + t_max·direction` with 0 ≤ t_min ≤ t_max ≤ 1,
    /// lies in the convex hull of the rays' origins and the ball `light` (centre, radius), so
    /// a backend may first find the few primitives in that hull and test only those. The
    /// answers are `self.occluded(&rays[i])`, except that a backend may refuse a triangle's
    /// hit when the ray's segment does not cross the triangle's plane (exactly, in double
    /// precision): such a hit is rounding, typically the surface the ray leaves. The default
    /// asks [`Accelerator::occluded`] ray by ray.
    ///
    /// # Panics
    /// When `occluded` is shorter than `rays`.
    fn occluded_bundle(&self, rays: &[Ray], light: (Vec3, f32), occluded: &mut [bool]) {
        let _ = light;
        for (ray, out) in rays.iter().zip(&mut occluded[..rays.len()]) {
            *out = self.occluded(ray);
        }
    }

    /// Shadow prediction over one bundle (the same kind of bundle as
    /// [`Accelerator::occluded_bundle`]'s): `rays[..probes]` are the probes, traced first, into
    /// `occluded[..probes]`. When the probes agree (at least one probe, every one occluded or
    /// none) the other rays are not traced, `occluded[probes..]` is left as it was, and the
    /// common answer is returned ([`Prediction::Shadowed`] or [`Prediction::Lit`]); otherwise
    /// (they disagree, or there is no probe) every other ray is traced too, into
    /// `occluded[probes..]`, and [`Prediction::Traced`] is returned, as it is when every ray is
    /// a probe (`probes == rays.len()`). Each answer traced is
    /// [`Accelerator::occluded_bundle`]'s for the whole bundle. The default traces the probes
    /// and then, if needed, the others with two calls of [`Accelerator::occluded_bundle`]; the
    /// kd-tree finds the primitives of the whole bundle's hull once and tests both groups
    /// against them.
    ///
    /// # Panics
    /// When `occluded` is shorter than `rays` or `probes` exceeds `rays.len()`.
    fn occluded_bundle_predicted(&self, rays: &[Ray], probes: usize, light: (Vec3, f32), occluded: &mut [bool]) -> Prediction {
        predict_in_two_bundles(self, rays, probes, light, occluded)
    }

    /// [`Accelerator::occluded_bundle_predicted`] for a bundle whose rays are made only when
    /// they are needed. A backend that can tell from `shape` alone that nothing is in the way
    /// of any ray the shape allows returns `None` without calling `make_rays`: every ray of
    /// the bundle is unoccluded, none was traced. Otherwise it calls `make_rays` once, which
    /// must push the bundle's `shape.rays` rays (probes first, as `shape` says), and returns
    /// `Some` of [`Accelerator::occluded_bundle_predicted`]'s answer for them, with the same
    /// `occluded`. The default always makes the rays; the kd-tree answers `None` when the
    /// walk of the bundle's hull finds no primitive.
    ///
    /// # Panics
    /// When `occluded` is shorter than the rays or `probes` exceeds their number, or `make_rays`
    /// pushes more than [`BUNDLE_RAYS`].
    fn occluded_bundle_deferred(
        &self,
        shape: BundleShape,
        probes: usize,
        make_rays: &mut dyn FnMut(&mut ArrayVec<Ray, BUNDLE_RAYS>),
        occluded: &mut [bool],
    ) -> Option<Prediction> {
        Some(predict_made_rays(self, shape, probes, make_rays, occluded))
    }
}

/// [`Accelerator::occluded_bundle_deferred`] that always makes the rays (the trait's default):
/// [`Accelerator::occluded_bundle_predicted`] on them.
pub fn predict_made_rays<A: Accelerator + ?Sized>(
    accelerator: &A,
    shape: BundleShape,
    probes: usize,
    make_rays: &mut dyn FnMut(&mut ArrayVec<Ray, BUNDLE_RAYS>),
    occluded: &mut [bool],
) -> Prediction {
    let mut rays = ArrayVec::new();
    make_rays(&mut rays);
    accelerator.occluded_bundle_predicted(&rays, probes, shape.light, occluded)
}

/// [`Accelerator::occluded_bundle_predicted`] as two calls of
/// [`Accelerator::occluded_bundle`]: the probes, then, only if they disagree, the others (the
/// trait's default, for backends without a walk of their own).
///
/// # Panics
/// When `occluded` is shorter than `rays` or `probes` exceeds `rays.len()`.
pub fn predict_in_two_bundles<A: Accelerator + ?Sized>(
    accelerator: &A,
    rays: &[Ray],
    probes: usize,
    light: (Vec3, f32),
    occluded: &mut [bool],
) -> Prediction {
    let (probe_rays, others) = rays.split_at(probes);
    let (probe_answers, other_answers) = occluded[..rays.len()].split_at_mut(probes);
    accelerator.occluded_bundle(probe_rays, light, probe_answers);
    if let Some(agreed) = Prediction::agreement(probe_answers, others.len()) {
        return agreed;
    }
    accelerator.occluded_bundle(others, light, other_answers);
    Prediction::Traced
}

/// What [`Accelerator::occluded_bundle_predicted`] did with a bundle's rays after its probes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prediction {
    /// Every probe was occluded: the others were not traced.
    Shadowed,
    /// No probe was occluded: the others were not traced.
    Lit,
    /// Every ray was traced.
    Traced,
}

impl Prediction {
    /// The prediction from the probes' answers when `others` rays are left: `Shadowed` or
    /// `Lit` when there are others and at least one probe and the probes agree, else `None`
    /// (the others must be traced).
    #[must_use]
    #[inline]
    pub fn agreement(probes: &[bool], others: usize) -> Option<Prediction> {
        let first = *probes.first()?;
        if others == 0 || probes.iter().any(|&p| p != first) {
            return None;
        }
        Some(if first { Prediction::Shadowed } else { Prediction::Lit })
    }
}

/// The backends the program knows, by their command-line names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AcceleratorKind {
    /// Brute force: every ray against every primitive. The reference.
    List,
    /// The thesis' SAH kd-tree.
    KdTree,
    /// The same kd-tree built by binned SAH down to its leaves
    /// ([`kdtree::KdTreeOptions::binned_to_leaves`]): about twice as fast to build, rays a
    /// few per cent slower.
    KdTreeBinned,
    /// Intel Embree through FFI: Embree's BVH, with turboray's watertight triangle test in
    /// its callbacks (the same hits as the list backend; no ray escapes a closed mesh).
    Embree,
    /// Intel Embree with its own (robust-mode) triangles: the fastest single-ray traversal,
    /// but a ray aimed exactly at a vertex shared by several triangles can slip through a
    /// closed mesh (about 1 in 2 000 such rays; see `tests/suite/embree.rs`).
    EmbreeNative,
}

impl AcceleratorKind {
    pub const ALL: [AcceleratorKind; 5] = [
        AcceleratorKind::List,
        AcceleratorKind::KdTree,
        AcceleratorKind::KdTreeBinned,
        AcceleratorKind::Embree,
        AcceleratorKind::EmbreeNative,
    ];

    /// The name used on the command line and in scene files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            AcceleratorKind::List => "list",
            AcceleratorKind::KdTree => "kdtree",
            AcceleratorKind::KdTreeBinned => "kdtree-binned",
            AcceleratorKind::Embree => "embree",
            AcceleratorKind::EmbreeNative => "embree-native",
        }
    }

    /// A few words on what the backend is, for the command line's help (`None`: the name says
    /// it).
    #[must_use]
    pub fn note(self) -> Option<&'static str> {
        match self {
            AcceleratorKind::List => Some("brute force"),
            AcceleratorKind::KdTree => None,
            AcceleratorKind::KdTreeBinned => Some("the kd-tree binned to its leaves: faster to build"),
            AcceleratorKind::Embree => Some("watertight"),
            AcceleratorKind::EmbreeNative => Some("Embree's own triangles"),
        }
    }

    /// Every backend's name, in [`AcceleratorKind::ALL`]'s order, as a sentence's list:
    /// `"list, kdtree, kdtree-binned, embree or embree-native"` (for messages and help).
    #[must_use]
    pub fn names_sentence() -> String {
        sentence(Self::ALL.iter().map(|k| k.name().to_owned()).collect())
    }

    /// [`Self::names_sentence`] with each backend's [`Self::note`] in parentheses after its
    /// name: `"list (brute force), kdtree, …"` (for the command line's help).
    #[must_use]
    pub fn names_sentence_with_notes() -> String {
        sentence(Self::ALL.iter().map(|k| k.note().map_or_else(|| k.name().to_owned(), |note| format!("{} ({note})", k.name()))).collect())
    }

    /// Parses a command-line / scene-file name.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether this build of turboray contains the backend.
    #[must_use]
    pub fn is_built(self) -> bool {
        self.missing_reason().is_none()
    }

    /// Why this build of turboray lacks the backend, for messages; `None` when it has it.
    #[must_use]
    pub fn missing_reason(self) -> Option<&'static str> {
        match self {
            AcceleratorKind::List | AcceleratorKind::KdTree | AcceleratorKind::KdTreeBinned => None,
            AcceleratorKind::Embree | AcceleratorKind::EmbreeNative => (!cfg!(any(feature = "embree", feature = "embree4")))
                .then_some("this turboray was built without Embree (the `embree` feature is off)"),
        }
    }

    /// The backends this build contains, in [`AcceleratorKind::ALL`]'s order.
    pub fn built() -> impl Iterator<Item = AcceleratorKind> {
        Self::ALL.into_iter().filter(|k| k.is_built())
    }
}

impl std::fmt::Display for AcceleratorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::AcceleratorKind;

    #[test]
    fn names_round_trip_and_the_sentence_lists_every_backend() {
        for kind in AcceleratorKind::ALL {
            assert_eq!(AcceleratorKind::from_name(kind.name()), Some(kind));
        }
        assert_eq!(AcceleratorKind::names_sentence(), "list, kdtree, kdtree-binned, embree or embree-native");
        assert_eq!(
            AcceleratorKind::names_sentence_with_notes(),
            "list (brute force), kdtree, kdtree-binned (the kd-tree binned to its leaves: faster to build), embree (watertight) or \
             embree-native (Embree's own triangles)"
        );
        for kind in AcceleratorKind::ALL {
            assert_eq!(kind.is_built(), AcceleratorKind::built().any(|k| k == kind));
            assert_eq!(kind.is_built(), kind.missing_reason().is_none());
        }
    }
}
