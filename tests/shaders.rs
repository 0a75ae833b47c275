//! Every shader variant parses and validates with naga, on any machine,
//! GPU or not.

use pamsnake::backends::gpu::{shader, LINK_BUCKETS};
use pamsnake::backends::Precision;

#[test]
fn every_kernel_variant_validates() {
    for precision in [Precision::F32, Precision::F64] {
        for bucket in LINK_BUCKETS {
            let source = shader::simulate_source(precision, bucket);
            if let Err(e) = shader::validate(&source) {
                panic!("{} kernel for {bucket} links:\n{e}", precision.name());
            }
        }
    }
}
