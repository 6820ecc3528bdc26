//! The vision process.

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn main() {
    runtime::service::main(
        "vision",
        env!("CARGO_PKG_DESCRIPTION"),
        vision::service::run,
    )
}
