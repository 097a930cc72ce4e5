//! Makes the extension module find a prebuilt, shared HiGHS at run time, as the root crate's
//! build.rs does for the binaries: when highs-sys links the `libhighs.so` that
//! `scripts/ensure-deps.sh` puts in `.deps/`, its directory becomes an rpath of `_stlc.so`.
//! (Such a build is for this checkout; without `.deps/` HiGHS is compiled from source and
//! linked statically, and nothing is added.)

fn main() {
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    println!("cargo:rerun-if-changed=build.rs");
    if let Ok(libdir) = pkg_config::get_variable("highs", "libdir")
        && !libdir.is_empty()
    {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{libdir}");
        // After the checkout's copy, the one a repaired wheel carries (maturin's auditwheel
        // repair puts external libraries in `stlc.libs/` beside the package).
        println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../stlc.libs");
    }
}
