fn main() {
    println!("spheroid");
}
