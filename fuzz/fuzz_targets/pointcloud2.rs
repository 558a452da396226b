//! sensor_msgs/PointCloud2 messages in both serializations: any bytes give a cloud or an error
//! naming the field, never a panic; a cloud decoded re-encodes and decodes to the same points.
#![no_main]
use libfuzzer_sys::fuzz_target;
use primgrasp_cloud::ros::{decode_pointcloud2, encode_pointcloud2, Encoding};

fuzz_target!(|data: &[u8]| {
    for e in [Encoding::Cdr, Encoding::Ros1] {
        if let Ok((c, h)) = decode_pointcloud2(data, e) {
            assert_eq!(c.points.len(), c.width * c.height);
            let (back, hb) = decode_pointcloud2(&encode_pointcloud2(&c, &h, e), e).expect("own output decodes");
            assert_eq!(hb, h);
            assert_eq!(back.points.len(), c.points.len());
            for (p, q) in back.points.iter().zip(&c.points) {
                for k in 0..3 {
                    assert!(p[k].to_bits() == q[k].to_bits() || (p[k].is_nan() && q[k].is_nan()));
                }
            }
        }
    }
});
