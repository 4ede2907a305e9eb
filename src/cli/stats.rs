//! `--stats`: the statistics block printed after a render (like pbrt's and POV-Ray's), and
//! the same numbers as keys of the `--json` summary.

use turboray::render::RenderStatistics;
use turboray::stats::{AcceleratorStatistics, PhaseSeconds};

/// Everything `--stats` reports about one render.
pub struct RunStatistics<'a> {
    pub phases: PhaseSeconds,
    pub render: &'a RenderStatistics,
    pub accelerator: AcceleratorStatistics,
    /// Peak resident memory of the process, bytes (`None` where the system does not say).
    pub peak_memory_bytes: Option<u64>,
}

/// `bytes` in MiB with two decimals, or in KiB below one MiB.
fn mebibytes(bytes: f64) -> String {
    if bytes < f64::from(1 << 20) {
        format!("{:.1} KiB", bytes / 1024.0)
    } else {
        format!("{:.2} MiB", bytes / f64::from(1 << 20))
    }
}

impl RunStatistics<'_> {
    /// The rays of each kind with their name, in the order they are printed.
    fn rays_by_kind(&self) -> [(&'static str, u64); 3] {
        let rays = &self.render.rays;
        [("primary", rays.primary), ("shadow", rays.shadow), ("secondary", rays.secondary)]
    }

    /// Rays per second of the render's wall-clock time (all kinds are traced interleaved, so
    /// each kind's throughput is its share of that time's rays).
    fn per_second(&self, rays: u64) -> f64 {
        rays as f64 / self.render.seconds.max(1e-9)
    }

    /// The block, several lines, each ending in a newline.
    pub fn block(&self) -> String {
        use std::fmt::Write;
        let mut out = String::from("Statistics\n");
        let p = &self.phases;
        let _ = writeln!(
            out,
            "  Time                   parse {:.3} s, build {:.3} s, render {:.3} s, write {:.3} s (total {:.3} s)",
            p.parse,
            p.build,
            p.render,
            p.write,
            p.total()
        );
        let total = self.render.rays.total();
        let _ = writeln!(out, "  Rays                   {total:>14} {:>10.3} Mrays/s", self.per_second(total) / 1e6);
        for (kind, rays) in self.rays_by_kind() {
            let share = if total == 0 { 0.0 } else { 100.0 * rays as f64 / total as f64 };
            let _ = writeln!(out, "    {kind:<20} {rays:>14} {:>10.3} Mrays/s ({share:.1} %)", self.per_second(rays) / 1e6);
        }
        let a = &self.accelerator;
        let memory = a.memory_bytes.map_or_else(|| "not reported".to_owned(), |b| mebibytes(b as f64));
        let _ = writeln!(
            out,
            "  Accelerator            {}: build {:.3} s, memory {memory}, {} primitives, {} moving object(s)",
            a.kind, a.build_seconds, a.primitives, a.moving_objects
        );
        if let Some(t) = &a.kd_tree {
            let _ = writeln!(out, "    nodes                {} ({} leaves, {} of them empty)", t.nodes, t.leaves, t.empty_leaves);
            let _ = writeln!(out, "    depth                max {}, mean {:.2} over the leaves", t.max_depth, t.mean_depth);
            let _ = writeln!(
                out,
                "    primitives per leaf  mean {:.2}, max {} ({} references to {} primitives)",
                t.mean_primitives_per_leaf, t.max_primitives_per_leaf, t.references, t.primitives
            );
        }
        if let Some(version) = a.embree_version {
            let _ = writeln!(
                out,
                "    Embree {}.{}.{}: its API reports no tree shape (memory: its memory monitor's count)",
                version / 10000,
                version / 100 % 100,
                version % 100
            );
        }
        let peak = self.peak_memory_bytes.map_or_else(|| "not reported by this system".to_owned(), |b| mebibytes(b as f64));
        let _ = writeln!(out, "  Peak memory            {peak}");
        let pixels: u64 = self.render.pixels_by_samples.values().sum();
        let _ =
            writeln!(out, "  Samples per pixel      mean {:.2} over {pixels} pixels", self.render.samples as f64 / pixels.max(1) as f64);
        let most = self.render.pixels_by_samples.values().copied().max().unwrap_or(0).max(1);
        for (&samples, &count) in &self.render.pixels_by_samples {
            let bar = "#".repeat(((40 * count).div_ceil(most)) as usize);
            let _ = writeln!(out, "    {samples:>8} {count:>12} ({:>5.1} %) {bar}", 100.0 * count as f64 / pixels.max(1) as f64);
        }
        out
    }

    /// Adds the block's numbers to the `--json` summary `json` (an object).
    pub fn add_to_json(&self, json: &mut serde_json::Value) {
        use serde_json::json;
        let p = &self.phases;
        let a = &self.accelerator;
        let mut keys = json!({
            "time_parse_seconds": p.parse,
            "time_build_seconds": p.build,
            "time_render_seconds": p.render,
            "time_write_seconds": p.write,
            "accel_build_seconds": a.build_seconds,
            "accel_memory_bytes": a.memory_bytes,
            "accel_primitives": a.primitives,
            "accel_moving_objects": a.moving_objects,
            "peak_memory_bytes": self.peak_memory_bytes,
            "samples_histogram": self.render.pixels_by_samples.iter()
                .map(|(samples, pixels)| json!({"samples": samples, "pixels": pixels}))
                .collect::<Vec<_>>(),
        });
        for (kind, rays) in self.rays_by_kind() {
            keys[format!("rays_{kind}_per_second")] = json!(self.per_second(rays));
        }
        if let Some(t) = &a.kd_tree {
            keys["accel_nodes"] = json!(t.nodes);
            keys["accel_leaves"] = json!(t.leaves);
            keys["accel_empty_leaves"] = json!(t.empty_leaves);
            keys["accel_max_depth"] = json!(t.max_depth);
            keys["accel_mean_depth"] = json!(t.mean_depth);
            keys["accel_mean_primitives_per_leaf"] = json!(t.mean_primitives_per_leaf);
            keys["accel_max_primitives_per_leaf"] = json!(t.max_primitives_per_leaf);
            keys["accel_references"] = json!(t.references);
        }
        if let Some(version) = a.embree_version {
            keys["accel_embree_version"] = json!(version);
        }
        if let (Some(summary), serde_json::Value::Object(keys)) = (json.as_object_mut(), keys) {
            summary.extend(keys);
        }
    }
}
