//! Building any backend by its kind, behind one enum, for the tools that compare backends
//! (`turboray compare`, `turboray bench`) and for the command line's choice.

use arrayvec::ArrayVec;

use crate::accel::kdtree::{KdTree, KdTreeOptions};
use crate::accel::list::ListAccelerator;
use crate::accel::with_motion::WithMotion;
use crate::accel::{Accelerator, AcceleratorKind, BundleShape, Prediction, BUNDLE_RAYS};
use crate::geometry::{Geometry, Hit};
use crate::math::{Ray, Vec3};

/// A built backend of any kind. Moving objects are handled by [`WithMotion`] in the kd-tree
/// and Embree; the list backend tests them itself.
// The kd-tree's variant is much larger than the list's; a backend is built once per render and
// never stored in bulk, and boxing it would only add an indirection.
#[allow(clippy::large_enum_variant)]
pub enum Backend<'g> {
    List(ListAccelerator<'g>),
    KdTree(WithMotion<KdTree>),
    #[cfg(any(feature = "embree", feature = "embree4"))]
    Embree(WithMotion<crate::accel::embree::EmbreeAccelerator>),
}

impl<'g> Backend<'g> {
    /// Builds the backend `kind` over `geometry` (the kd-tree with `options`, binned to the
    /// leaves for `kdtree-binned` and not for `kdtree` whatever `options` say; `embree` with
    /// the watertight triangle test, `embree-native` with Embree's own triangles).
    ///
    /// # Errors
    /// A message when the backend is not in this build or fails to build.
    pub fn build(kind: AcceleratorKind, geometry: &'g Geometry, options: &KdTreeOptions) -> Result<Self, String> {
        match kind {
            AcceleratorKind::List => Ok(Backend::List(ListAccelerator::new(geometry))),
            AcceleratorKind::KdTree | AcceleratorKind::KdTreeBinned => {
                let options = KdTreeOptions { binned_to_leaves: kind == AcceleratorKind::KdTreeBinned, ..*options };
                WithMotion::build(geometry, |g| KdTree::try_build(g, &options))
                    .map(Backend::KdTree)
                    .map_err(|e| format!("cannot build the kd-tree: {e}"))
            }
            #[cfg(any(feature = "embree", feature = "embree4"))]
            AcceleratorKind::Embree | AcceleratorKind::EmbreeNative => {
                use crate::accel::embree::{Device, EmbreeAccelerator, TriangleTest};
                let test = if kind == AcceleratorKind::Embree { TriangleTest::Watertight } else { TriangleTest::Embree };
                let device = Device::new().map_err(|e| format!("cannot start Embree: {e}"))?;
                WithMotion::build(geometry, |g| EmbreeAccelerator::build_with(&device, g, test))
                    .map(Backend::Embree)
                    .map_err(|e| format!("cannot build the Embree scene: {e}"))
            }
            #[cfg(not(any(feature = "embree", feature = "embree4")))]
            AcceleratorKind::Embree | AcceleratorKind::EmbreeNative => {
                Err("this turboray was built without Embree (the `embree` feature is off)".to_owned())
            }
        }
    }

    /// The kind of this backend.
    #[must_use]
    pub fn kind(&self) -> AcceleratorKind {
        match self {
            Backend::List(_) => AcceleratorKind::List,
            Backend::KdTree(a) if a.static_part().options().binned_to_leaves => AcceleratorKind::KdTreeBinned,
            Backend::KdTree(_) => AcceleratorKind::KdTree,
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => match a.static_part().triangle_test() {
                crate::accel::embree::TriangleTest::Watertight => AcceleratorKind::Embree,
                crate::accel::embree::TriangleTest::Embree => AcceleratorKind::EmbreeNative,
            },
        }
    }
}

impl Accelerator for Backend<'_> {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        match self {
            Backend::List(a) => a.intersect(ray),
            Backend::KdTree(a) => a.intersect(ray),
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => a.intersect(ray),
        }
    }

    fn occluded(&self, ray: &Ray) -> bool {
        match self {
            Backend::List(a) => a.occluded(ray),
            Backend::KdTree(a) => a.occluded(ray),
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => a.occluded(ray),
        }
    }

    fn intersect_packet(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        match self {
            Backend::List(a) => a.intersect_packet(rays, hits),
            Backend::KdTree(a) => a.intersect_packet(rays, hits),
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => a.intersect_packet(rays, hits),
        }
    }

    fn occluded_packet(&self, rays: &[Ray], occluded: &mut [bool]) {
        match self {
            Backend::List(a) => a.occluded_packet(rays, occluded),
            Backend::KdTree(a) => a.occluded_packet(rays, occluded),
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => a.occluded_packet(rays, occluded),
        }
    }

    fn occluded_bundle(&self, rays: &[Ray], light: (Vec3, f32), occluded: &mut [bool]) {
        match self {
            Backend::List(a) => a.occluded_bundle(rays, light, occluded),
            Backend::KdTree(a) => a.occluded_bundle(rays, light, occluded),
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => a.occluded_bundle(rays, light, occluded),
        }
    }

    fn occluded_bundle_predicted(&self, rays: &[Ray], probes: usize, light: (Vec3, f32), occluded: &mut [bool]) -> Prediction {
        match self {
            Backend::List(a) => a.occluded_bundle_predicted(rays, probes, light, occluded),
            Backend::KdTree(a) => a.occluded_bundle_predicted(rays, probes, light, occluded),
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => a.occluded_bundle_predicted(rays, probes, light, occluded),
        }
    }

    fn occluded_bundle_deferred(
        &self,
        shape: BundleShape,
        probes: usize,
        make_rays: &mut dyn FnMut(&mut ArrayVec<Ray, BUNDLE_RAYS>),
        occluded: &mut [bool],
    ) -> Option<Prediction> {
        match self {
            Backend::List(a) => a.occluded_bundle_deferred(shape, probes, make_rays, occluded),
            Backend::KdTree(a) => a.occluded_bundle_deferred(shape, probes, make_rays, occluded),
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => a.occluded_bundle_deferred(shape, probes, make_rays, occluded),
        }
    }
}
