//! The control process.

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn main() {
    runtime::service::main(
        "control",
        env!("CARGO_PKG_DESCRIPTION"),
        control::service::run,
    )
}
