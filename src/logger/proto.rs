//! Protobuf output of a logger conversion (the option beside JSON): each topic's message
//! type is built at run time as a proto2 `FileDescriptorSet` (prost-types) and stored in
//! the MCAP schema record, so Foxglove and Rerun's MCAP importer decode it. Every field
//! is `optional` (a sample omits channels it does not carry); the logger's channel name
//! and unit are kept as the field's leading comment, first line `Name [unit]`. Messages
//! are encoded here directly (doubles, an int64 and a string are all they need).

use prost::Message;
use prost_types::field_descriptor_proto::Label;
pub(super) use prost_types::field_descriptor_proto::Type;
use prost_types::source_code_info::Location;
use prost_types::{
    DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet, SourceCodeInfo,
};

/// One field of a generated message.
pub(super) struct ProtoField {
    pub name: String,
    pub ty: Type,
    /// Leading comment: `Name [unit]`, then a description line.
    pub comment: String,
}

/// A double field.
pub(super) fn double(name: &str, comment: String) -> ProtoField {
    ProtoField {
        name: name.to_string(),
        ty: Type::Double,
        comment,
    }
}

/// The message name of a rate group (`Rate20Hz`, `Rate0_5Hz`).
pub(super) fn rate_message(rate_text: &str) -> String {
    format!("Rate{}Hz", rate_text.replace('.', "_"))
}

/// The encoded `FileDescriptorSet` of one message `package.message` whose fields are
/// numbered 1, 2, … in order.
pub(super) fn descriptor_set(
    package: &str,
    message: &str,
    doc: &str,
    fields: &[ProtoField],
) -> Vec<u8> {
    let span = vec![0, 0, 0];
    let mut location = vec![Location {
        path: vec![4, 0],
        span: span.clone(),
        leading_comments: Some(format!(" {doc}\n")),
        ..Default::default()
    }];
    location.extend(fields.iter().enumerate().map(|(i, f)| Location {
        path: vec![4, 0, 2, i as i32],
        span: span.clone(),
        leading_comments: Some(format!(" {}\n", f.comment.replace('\n', "\n "))),
        ..Default::default()
    }));
    let file = FileDescriptorProto {
        name: Some(format!("{}/{message}.proto", package.replace('.', "/"))),
        package: Some(package.to_string()),
        message_type: vec![DescriptorProto {
            name: Some(message.to_string()),
            field: fields
                .iter()
                .enumerate()
                .map(|(i, f)| FieldDescriptorProto {
                    name: Some(f.name.clone()),
                    number: Some(i as i32 + 1),
                    label: Some(Label::Optional as i32),
                    r#type: Some(f.ty as i32),
                    json_name: Some(f.name.clone()),
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }],
        syntax: Some("proto2".to_string()),
        source_code_info: Some(SourceCodeInfo { location }),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

fn varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

/// Field `n` as a double.
pub(super) fn put_double(buf: &mut Vec<u8>, n: u32, v: f64) {
    varint(buf, (u64::from(n) << 3) | 1);
    buf.extend_from_slice(&v.to_le_bytes());
}

/// Field `n` as an int64.
pub(super) fn put_int64(buf: &mut Vec<u8>, n: u32, v: i64) {
    varint(buf, u64::from(n) << 3);
    varint(buf, v as u64);
}

/// Field `n` as a string.
pub(super) fn put_string(buf: &mut Vec<u8>, n: u32, s: &str) {
    varint(buf, (u64::from(n) << 3) | 2);
    varint(buf, s.len() as u64);
    buf.extend_from_slice(s.as_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_like_prost() {
        #[derive(Clone, PartialEq, prost::Message)]
        struct M {
            #[prost(double, optional, tag = "1")]
            a: Option<f64>,
            #[prost(int64, optional, tag = "2")]
            b: Option<i64>,
            #[prost(string, optional, tag = "3")]
            c: Option<String>,
            #[prost(double, optional, tag = "300")]
            d: Option<f64>,
        }
        let mut buf = Vec::new();
        put_double(&mut buf, 1, 19.9);
        put_int64(&mut buf, 2, 300);
        put_string(&mut buf, 3, "beacon");
        put_double(&mut buf, 300, -1.5);
        let m = M::decode(buf.as_slice()).unwrap();
        assert_eq!(
            m,
            M {
                a: Some(19.9),
                b: Some(300),
                c: Some("beacon".into()),
                d: Some(-1.5)
            }
        );
        let set = FileDescriptorSet::decode(
            descriptor_set(
                "lapmcap.logger.motec",
                "Rate20Hz",
                "doc",
                &[double("G_Force_Lat", "G Force Lat [G]".into())],
            )
            .as_slice(),
        )
        .unwrap();
        let f = &set.file[0].message_type[0].field[0];
        assert_eq!((f.name(), f.number()), ("G_Force_Lat", 1));
        assert_eq!(rate_message("0.5"), "Rate0_5Hz");
    }
}
