fn main() {
    println!("stylegestures: being written");
}
