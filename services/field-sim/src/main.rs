//! The field-sim process: the simulated world.

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn main() {
    runtime::service::main(
        "field-sim",
        env!("CARGO_PKG_DESCRIPTION"),
        field_sim::service::run,
    )
}
