//! Build script: with feature `embree` (and not `embree4`), finds Embree 3 and generates its
//! bindings with bindgen into `$OUT_DIR/embree3_bindings.rs`.
//!
//! * Prefix: `/usr` (Debian 12's `libembree-dev`: headers in `/usr/include/embree3`, library
//!   `libembree3.so` on the default search path), or `$EMBREE_DIR` (headers in
//!   `$EMBREE_DIR/include/embree3`, library in `$EMBREE_DIR/lib`, which is also put on the
//!   run-time search path of this package's binaries).
//! * A missing header or a missing libclang stops the build with one sentence naming the
//!   Debian packages to install; nothing here panics on a user's machine state.
//! * With feature `embree4` the crate `embree4-sys` provides bindings and linking, and this
//!   script does nothing. Without either feature it does nothing either.
//!
//! With feature `denoise`: the `oidn` crate's build script links `libOpenImageDenoise` from
//! `$OIDN_DIR/lib` (`.cargo/config.toml` sets it to `.deps/oidn`, which `scripts/install-deps`
//! fills); this script puts that directory on the run-time search path of this package's
//! binaries, tests and benches (rpath), so they run without `LD_LIBRARY_PATH`, and stops the
//! build with one sentence when the library is not there.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");
    let embree3 = std::env::var_os("CARGO_FEATURE_EMBREE").is_some();
    let embree4 = std::env::var_os("CARGO_FEATURE_EMBREE4").is_some();
    if embree3 && !embree4 {
        #[cfg(feature = "embree")]
        embree3::generate();
    }
    if std::env::var_os("CARGO_FEATURE_DENOISE").is_some() {
        open_image_denoise_rpath();
    }
}

/// The rpath to `$OIDN_DIR/lib`, after checking that the library is there.
fn open_image_denoise_rpath() {
    println!("cargo:rerun-if-env-changed=OIDN_DIR");
    let Some(prefix) = std::env::var_os("OIDN_DIR").filter(|p| !p.is_empty()).map(std::path::PathBuf::from) else {
        println!("cargo:warning=turboray's `denoise` feature: OIDN_DIR is not set (.cargo/config.toml sets it); the oidn crate falls back to pkg-config");
        return;
    };
    let lib_dir = prefix.join("lib");
    let library = lib_dir.join("libOpenImageDenoise.so");
    println!("cargo:rerun-if-changed={}", library.display());
    if !library.exists() {
        let sentence = format!(
            "turboray's `denoise` feature needs Open Image Denoise, but {} does not exist: run `scripts/install-deps` \
             (it fetches OIDN 2.5.1 into .deps/oidn), or point OIDN_DIR at an OIDN 2 prefix, or build without it \
             using `--no-default-features --features embree`",
            library.display()
        );
        println!("cargo:warning={sentence}");
        eprintln!("error: {sentence}");
        std::process::exit(1);
    }
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
}

#[cfg(feature = "embree")]
mod embree3 {
    use std::path::{Path, PathBuf};

    /// What to install, said once for every way the build can fail to find its tools.
    const INSTALL: &str = "install them with `apt-get install libembree-dev libclang-dev` (Debian 12), \
                           or point EMBREE_DIR at an Embree 3 prefix, or build without Embree \
                           using `--no-default-features`";

    /// Prints the one-sentence reason (and, on a line of its own, the underlying tool's
    /// detail, cut to 300 characters) and stops the build script with a failure.
    fn fail(sentence: &str, detail: Option<&str>) -> ! {
        if let Some(detail) = detail {
            let short: String = detail.chars().take(300).collect();
            eprintln!("detail: {short}");
        }
        println!("cargo:warning={sentence}");
        eprintln!("error: {sentence}");
        std::process::exit(1);
    }

    /// Strips the C prefix of enum variants the way
    /// embree4-sys does (`RTC_FORMAT_FLOAT3` → `RTCFormat::FLOAT3`), so that the Rust code is
    /// the same for both Embree versions.
    #[derive(Debug)]
    struct StripPrefixes;

    impl bindgen::callbacks::ParseCallbacks for StripPrefixes {
        fn enum_variant_name(
            &self,
            _enum_name: Option<&str>,
            original_variant_name: &str,
            _variant_value: bindgen::callbacks::EnumVariantValue,
        ) -> Option<String> {
            const PREFIXES: [&str; 11] = [
                "RTC_FORMAT_",
                "RTC_BUILD_QUALITY_",
                "RTC_DEVICE_PROPERTY_",
                "RTC_ERROR_",
                "RTC_BUFFER_TYPE_",
                "RTC_GEOMETRY_TYPE_",
                "RTC_SUBDIVISION_MODE_",
                "RTC_CURVE_FLAG_",
                "RTC_SCENE_FLAG_",
                "RTC_BUILD_FLAG_",
                "RTC_INTERSECT_CONTEXT_FLAG_",
            ];
            PREFIXES
                .iter()
                .find_map(|p| original_variant_name.strip_prefix(p))
                .filter(|rest| rest.chars().next().is_some_and(|c| c.is_ascii_alphabetic()))
                .map(str::to_owned)
        }
    }

    pub fn generate() {
        let prefix = std::env::var_os("EMBREE_DIR").map(PathBuf::from);
        let include_dir = prefix.as_deref().unwrap_or(Path::new("/usr")).join("include");
        let header = include_dir.join("embree3").join("rtcore.h");
        println!("cargo:rerun-if-changed={}", header.display());
        if !header.is_file() {
            fail(
                &format!("turboray's `embree` feature needs the Embree 3 headers, but {} does not exist: {INSTALL}.", header.display()),
                None,
            );
        }
        if let Some(prefix) = &prefix {
            let lib_dir = prefix.join("lib");
            println!("cargo:rustc-link-search=native={}", lib_dir.display());
            // So that this package's binaries, tests and benches find the library at run
            // time without LD_LIBRARY_PATH.
            println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
        }
        println!("cargo:rustc-link-lib=embree3");

        let builder = bindgen::Builder::default()
            .header(header.to_string_lossy())
            .clang_arg(format!("-I{}", include_dir.display()))
            .allowlist_function("rtc.*")
            .allowlist_type("RTC.*")
            .allowlist_var("RTC.*")
            .rustified_enum("RTCFormat")
            .rustified_enum("RTCBuildQuality")
            .rustified_enum("RTCDeviceProperty")
            .rustified_enum("RTCBufferType")
            .rustified_enum("RTCGeometryType")
            .rustified_enum("RTCSubdivisionMode")
            // Received from Embree (error callback): a newtype, so an unknown code is no UB.
            .newtype_enum("RTCError")
            .bitfield_enum("RTC.*Flags")
            .derive_default(true)
            .layout_tests(false)
            .formatter(bindgen::Formatter::None)
            .parse_callbacks(Box::new(StripPrefixes));

        // bindgen panics when it cannot load libclang; turn that into the one sentence. The
        // builder is consumed and nothing is observed after a panic, so AssertUnwindSafe holds.
        let previous_hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let generated = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || builder.generate()));
        std::panic::set_hook(previous_hook);
        let bindings = match generated {
            Ok(Ok(bindings)) => bindings,
            Ok(Err(error)) => fail(
                &format!("bindgen could not read the Embree 3 headers in {}: {INSTALL}.", include_dir.display()),
                Some(&error.to_string()),
            ),
            Err(panic) => {
                let reason = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                    .unwrap_or_else(|| "unknown reason".to_owned());
                fail(&format!("bindgen could not load libclang, which it needs to read the Embree 3 headers: {INSTALL}."), Some(&reason))
            }
        };
        let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default()).join("embree3_bindings.rs");
        if let Err(error) = bindings.write_to_file(&out) {
            fail(&format!("could not write the Embree 3 bindings to {}.", out.display()), Some(&error.to_string()));
        }
    }
}
