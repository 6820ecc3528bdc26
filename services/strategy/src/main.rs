//! The strategy process.

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn main() {
    runtime::service::main(
        "strategy",
        env!("CARGO_PKG_DESCRIPTION"),
        strategy::service::run,
    )
}
